"""Starting the ROS 1 nodes under Debian's Python (rospy is not on PyPI) from the venv's command line."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Sequence

ROS_PYTHON_ENV = "SEMANTIC_TWIN_ROS_PYTHON"
DEFAULT_ROS_PYTHON = "/usr/bin/python3"
LOOPBACK_MASTER = "http://127.0.0.1:11311"


class RosUnavailable(RuntimeError):
    """Debian's ROS 1 (rospy, rosmaster) is not installed here."""


def ros_python() -> str:
    """The interpreter that imports rospy: $SEMANTIC_TWIN_ROS_PYTHON or Debian's /usr/bin/python3."""
    return os.environ.get(ROS_PYTHON_ENV, DEFAULT_ROS_PYTHON)


def ros_missing() -> str | None:
    """Why ROS 1 cannot run here, or None if rospy imports and rosmaster is on PATH."""
    python = ros_python()
    if not Path(python).exists():
        return f"{python} not found (set ${ROS_PYTHON_ENV})"
    probe = subprocess.run([python, "-c", "import rospy, sensor_msgs.msg, nav_msgs.msg, tf2_msgs.msg, "
                            "trajectory_msgs.msg, geometry_msgs.msg"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"rospy and the message packages do not import under {python}: {probe.stderr.strip()[-300:]}"
    if shutil.which("rosmaster") is None:
        return "rosmaster is not on PATH"
    return None


def ros_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a node: robot_link importable, master and own address on loopback unless set."""
    env = dict(os.environ if base is None else base)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, *([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])])
    env.setdefault("ROS_MASTER_URI", LOOPBACK_MASTER)
    env.setdefault("ROS_IP", "127.0.0.1")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def node_command(module: str, argv: Sequence[str]) -> list[str]:
    """The command line that runs `robot_link.ros1.<module>` under the ROS Python."""
    return [ros_python(), "-m", f"robot_link.ros1.{module}", *argv]


def run_node(module: str, argv: Sequence[str]) -> int:
    """Run a node in the foreground (the CLI's sim-robot and ros1-bridge); its exit code."""
    why = ros_missing()
    if why is not None:
        raise RosUnavailable(f"ROS 1 is not available: {why}; see docs/robot.md for the Debian packages")
    os.execve(ros_python(), node_command(module, argv), ros_env())
    return 0  # not reached


def sim_argv(argv: Sequence[str]) -> list[str]:
    """sim-robot's arguments with TIAGo's URDF added (the ROS Python has no example-robot-data)."""
    from .tiago import tiago_urdf

    return [*argv, "--urdf", str(tiago_urdf())] if "--urdf" not in argv else list(argv)
