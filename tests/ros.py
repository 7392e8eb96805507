"""Real ROS 1 for tests: `rosmaster --core` on 127.0.0.1 and nodes under Debian's Python.

With CI set, a machine without ROS fails these tests (CI installs it); elsewhere they skip.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import pytest
from servers import free_port, stop, wait_until

from robot_link.launch import node_command, ros_env, ros_missing, ros_python

TESTS = Path(__file__).resolve().parent


def require_ros() -> None:
    """Fail under CI (which installs ROS), skip elsewhere, when ROS 1 is missing."""
    why = ros_missing()
    if why is None:
        return
    if os.environ.get("CI", "").lower() not in ("", "0", "false", "no"):
        pytest.fail(f"CI=true but ROS 1 is missing: {why}")
    pytest.skip(f"ROS 1 is missing: {why}")


@dataclass
class Master:
    """A running rosmaster and the environment its nodes need."""

    uri: str
    env: dict[str, str]
    proc: subprocess.Popen

    def start(self) -> None:
        port = self.uri.rsplit(":", 1)[1]
        self.proc = subprocess.Popen(["rosmaster", "--core", "-p", port], env=self.env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.wait_up()

    def wait_up(self, timeout_s: float = 20.0) -> None:
        import xmlrpc.client

        def answers() -> bool:
            try:
                xmlrpc.client.ServerProxy(self.uri).getPid("/test")
                return True
            except OSError:
                return False
        wait_until(answers, self.proc, f"rosmaster at {self.uri}", timeout_s)

    def stop(self) -> None:
        stop(self.proc)

    def node(self, module: str, argv: Sequence[str], log: Path) -> subprocess.Popen:
        """Start robot_link.ros1.<module> with this master; stdout and stderr into `log`."""
        return subprocess.Popen(node_command(module, argv), env=self.env, stdout=log.open("w"),
                                stderr=subprocess.STDOUT)

    def script(self, path: Path, argv: Sequence[str], timeout_s: float = 60.0) -> subprocess.CompletedProcess:
        """Run a test-side rospy script to the end."""
        return subprocess.run([ros_python(), str(path), *argv], env=self.env, capture_output=True, text=True,
                              timeout=timeout_s)


@pytest.fixture
def rosmaster(tmp_path: Path) -> Iterator[Master]:
    """A fresh `rosmaster --core` on a free loopback port."""
    require_ros()
    uri = f"http://127.0.0.1:{free_port()}"
    env = ros_env({k: v for k, v in os.environ.items() if not k.startswith("ROS_")})
    env.update(ROS_MASTER_URI=uri, ROS_IP="127.0.0.1", ROS_HOME=str(tmp_path / "ros_home"),
               ROS_LOG_DIR=str(tmp_path / "ros_log"))
    m = Master(uri, env, None)  # type: ignore[arg-type]
    m.start()
    yield m
    m.stop()
