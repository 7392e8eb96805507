"""TIAGo kinematics over Pinocchio: model, IK, trajectories, collisions, the Hey5 grasp.

    import kinematics
    robot = kinematics.TiagoModel()
    result = kinematics.solve_ik(robot, target)          # target: base_T_tool, pin.SE3 or 4x4
    plan = kinematics.plan_grasp(robot, obj, base_pose, obstacles=[table])
"""

from kinematics.collision import CollisionScene, WorldObstacle
from kinematics.collision_report import CollisionReport, Contact
from kinematics.consistency import PAPER_DH, compare_dh, consistency_report, render_markdown
from kinematics.errors import (InvalidArgumentError, InvalidConfigurationError, InvalidTargetError, KinematicsError,
                               UnknownFrameError, UnknownJointError)
from kinematics.base_pose import find_base_pose, search_base_pose
from kinematics.grasp import GraspPlan, plan_grasp, plan_place
from kinematics.grasp_poses import READY_CONFIGURATION, BasePose, GraspObject, Hold
from kinematics.hand import HandPosture, close_to_contact
from kinematics.ik import IKResult, solve_ik, solve_ik_batch
from kinematics.phases import Segment
from kinematics.receptacle import receptacle_walls
from kinematics.robot import TiagoModel, world_T_base
from kinematics.trajectory import Trajectory, quintic_trajectory

__all__ = [
    "PAPER_DH", "READY_CONFIGURATION", "BasePose", "CollisionReport", "CollisionScene", "Contact", "GraspObject",
    "GraspPlan", "HandPosture", "Hold", "IKResult", "InvalidArgumentError", "InvalidConfigurationError",
    "InvalidTargetError", "KinematicsError", "Segment", "TiagoModel", "Trajectory", "UnknownFrameError",
    "UnknownJointError", "WorldObstacle", "close_to_contact", "compare_dh", "consistency_report", "find_base_pose",
    "plan_grasp", "plan_place", "quintic_trajectory", "receptacle_walls", "render_markdown", "search_base_pose",
    "solve_ik", "solve_ik_batch", "world_T_base",
]
