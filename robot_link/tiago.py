"""TIAGo's joints, limits (read from its URDF), speeds and usual ROS 1 topic names."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

ARM_JOINTS: tuple[str, ...] = tuple(f"arm_{i}_joint" for i in range(1, 8))
TORSO_JOINTS: tuple[str, ...] = ("torso_lift_joint",)
HEAD_JOINTS: tuple[str, ...] = ("head_1_joint", "head_2_joint")
HAND_JOINTS: tuple[str, ...] = ("hand_thumb_joint", "hand_index_joint", "hand_mrl_joint")
HAND_OPEN: tuple[float, ...] = (0.0, 0.0, 0.0)  # the hand's postures are the twin's (semantic_twin.commands)

# PMB2 base (TIAGo's datasheet: 1 m/s top speed); the navigation stack's usual limits are lower
BASE_LINEAR_M_S = 1.0
BASE_ANGULAR_RAD_S = 1.05

# The arm's start posture: the planner's ready posture, clear of self-collision with the solid (convex-hull)
# links; the model's all-zero posture puts the fingers into the torso. A copy of
# kinematics.grasp_poses.READY_CONFIGURATION, because the ROS nodes run under Debian's python3 without Pinocchio
# (tests/test_robot_sim.py holds the two equal).
ARM_HOME: tuple[float, ...] = (0.86, 0.101, -3.142, 1.591, 0.936, -1.277, -1.104)

CONTROLLER_OF_KIND = {"arm_trajectory": "arm", "torso_trajectory": "torso", "head_trajectory": "head"}
JOINTS_OF_CONTROLLER = {"arm": ARM_JOINTS, "torso": TORSO_JOINTS, "head": HEAD_JOINTS, "hand": HAND_JOINTS}


@dataclass(frozen=True)
class Topics:
    """The ROS 1 topic names of one robot (TIAGo's defaults; each one configurable)."""

    joint_states: str = "/joint_states"
    odom: str = "/mobile_base_controller/odom"
    amcl_pose: str = "/amcl_pose"
    tf: str = "/tf"
    arm_command: str = "/arm_controller/command"
    torso_command: str = "/torso_controller/command"
    head_command: str = "/head_controller/command"
    hand_command: str = "/hand_controller/command"
    goal: str = "/move_base_simple/goal"

    def command_topic(self, controller: str) -> str:
        """The JointTrajectory topic of a controller (arm, torso, head, hand)."""
        return getattr(self, f"{controller}_command")


@dataclass(frozen=True)
class Limit:
    """One joint's position range (m or rad) and top speed (m/s or rad/s)."""

    lower: float
    upper: float
    velocity: float

    def clip(self, value: float) -> float:
        """value clamped into the range."""
        return min(max(value, self.lower), self.upper)


def urdf_limits(urdf: Path) -> dict[str, Limit]:
    """The limits of every revolute and prismatic joint of a URDF."""
    out: dict[str, Limit] = {}
    for joint in ET.parse(urdf).getroot().iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "prismatic") and limit is not None:
            out[joint.get("name", "")] = Limit(float(limit.get("lower", "-inf")), float(limit.get("upper", "inf")),
                                               float(limit.get("velocity", "inf")))
    return out


def tiago_urdf() -> Path:
    """TIAGo's URDF from example-robot-data (in the venv that runs the CLI)."""
    import example_robot_data as erd

    return Path(erd.getModelPath("tiago_description/robots/tiago.urdf")) / "tiago_description/robots/tiago.urdf"


def wrap(angle: float) -> float:
    """angle in (-π, π]."""
    return math.atan2(math.sin(angle), math.cos(angle))
