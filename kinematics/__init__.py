"""TIAGo kinematics over Pinocchio: model, IK, trajectories, collisions, the Hey5 grasp.

    import kinematics
    robot = kinematics.TiagoModel()
    result = kinematics.solve_ik(robot, target)          # target: base_T_tool, pin.SE3 or 4x4
    plan = kinematics.plan_grasp(robot, obj, base_pose, obstacles=[table])

The names below are imported on first use: a user of one module (say `kinematics.grasp_poses`) does not
pay for the others (the IK's numba start-up is most of the package's import time).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "CollisionScene": "collision", "WorldObstacle": "collision",
    "CollisionReport": "collision_report", "Contact": "collision_report",
    "PAPER_DH": "consistency", "compare_dh": "consistency", "consistency_report": "consistency",
    "render_markdown": "consistency",
    "InvalidArgumentError": "errors", "InvalidConfigurationError": "errors", "InvalidTargetError": "errors",
    "KinematicsError": "errors", "UnknownFrameError": "errors", "UnknownJointError": "errors",
    "find_base_pose": "base_pose", "search_base_pose": "base_pose",
    "GraspPlan": "grasp", "plan_grasp": "grasp", "plan_place": "grasp",
    "READY_CONFIGURATION": "grasp_poses", "BasePose": "grasp_poses", "GraspObject": "grasp_poses",
    "Hold": "grasp_poses",
    "HandPosture": "hand", "close_to_contact": "hand",
    "IKResult": "ik", "solve_ik": "ik", "solve_ik_batch": "ik",
    "Segment": "phases",
    "receptacle_walls": "receptacle",
    "TiagoModel": "robot", "world_T_base": "robot",
    "Trajectory": "trajectory", "quintic_trajectory": "trajectory",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'kinematics' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
