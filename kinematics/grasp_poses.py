"""The poses a grasp is planned between: the object's box, the base pose, the hold, the grasp frame beside the object.

Also the arm's reach bound (`arm_reach`, a proof, not a sample) and the shoulder's distance to a target,
the cheap screen every planner and the base-pose search run before any IK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from kinematics.chain import joint_path
from kinematics.collision import WorldObstacle
from kinematics.errors import InvalidArgumentError
from kinematics.hand import HandPosture, finger_joints
from kinematics.robot import Attached, TiagoModel, world_T_base

GRASP_FRAME = "hand_grasping_frame"  # at the finger bases; x out of the fingers, y the palm normal, z across them
BASE_RADIUS_M = 0.27  # PMB2 footprint (base.stl is 0.527 × 0.520 m)
SHOULDER_FRAME = "arm_1_link"
# The default start and the pose the arm folds to between motions: raised in front of the body
# (hand_grasping_frame 0.35 m ahead of the base centre, 0.06 m right, 1.12 m high, fingers forward), above
# table tops. TIAGo's own "home" tuck (0.20, -1.34, -0.20, 1.94, -1.57, 1.37, 0) puts the model's extended
# little finger into the torso's hull, and joint-space lines from a low tuck swing the elbow into a table
# 0.5 m ahead (measured on the tests' scene).
READY_CONFIGURATION: tuple[float, ...] = (0.86, 0.101, -3.142, 1.591, 0.936, -1.277, -1.104)
# The open hand's collision geometry spans, in the grasp frame, y ≤ 0.007 m (thumb and palm front) and
# z from −0.084 m (little finger) to +0.114 m (thumb). The object's near face stands this far along y:
PALM_CLEARANCE_M = 0.012
# and the grasp frame sits this high above the object's bottom (spread axis up / down), so the open
# fingers clear the object's support by 1 cm.
FINGER_BELOW_M = (0.095, 0.125)
HELD_MARGIN_M = 0.001  # the held box is this much smaller per side: it rests on its support without penetrating


@dataclass(frozen=True)
class GraspObject:
    """An object to grasp: world x, y, z of the bottom centre of its bounding box, yaw (rad), full size (m)."""

    name: str
    x: float
    y: float
    z: float
    yaw: float
    size_xyz: tuple[float, float, float]

    def __post_init__(self) -> None:
        values = [self.x, self.y, self.z, self.yaw, *self.size_xyz]
        if len(self.size_xyz) != 3 or not all(math.isfinite(v) for v in values) or min(self.size_xyz) <= 0:
            raise InvalidArgumentError(f"object {self.name!r}: pose must be finite and sizes positive")

    def world_T_center(self) -> pin.SE3:
        """Pose of the bounding box centre."""
        M = world_T_base(self.x, self.y, self.yaw)
        M.translation = np.array([self.x, self.y, self.z + 0.5 * self.size_xyz[2]])
        return M

    def as_obstacle(self) -> WorldObstacle:
        """The object's bounding box as a collision obstacle."""
        return WorldObstacle(self.name, self.world_T_center(), tuple(self.size_xyz))


@dataclass(frozen=True)
class BasePose:
    """Planar base pose in the home: x, y (m), yaw (rad)."""

    x: float
    y: float
    yaw: float

    def world_T_base(self) -> pin.SE3:
        """As an SE3."""
        return world_T_base(self.x, self.y, self.yaw)

@dataclass(frozen=True)
class Hold:
    """What the hand holds after a grasp: the object, grasp_T_object and the closed posture."""

    obj: GraspObject
    grasp_T_object: pin.SE3
    posture: HandPosture

def _footprint_half(obj: GraspObject, direction: np.ndarray) -> float:
    """Half-extent of the object's footprint along a horizontal unit direction."""
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    return 0.5 * (abs(c * direction[0] + s * direction[1]) * obj.size_xyz[0]
                  + abs(-s * direction[0] + c * direction[1]) * obj.size_xyz[1])


def side_grasp_poses(obj: GraspObject, base_pose: BasePose, *, approach_distance: float = 0.10,
                     azimuth_offset: float = 0.0, flip: bool = False,
                     heading: float | None = None) -> tuple[pin.SE3, pin.SE3]:
    """(world_T_approach, world_T_grasp) of hand_grasping_frame for a side grasp with the palm beside the object.

    The fingers (x) point horizontally from the robot towards the object, turned by azimuth_offset about
    the vertical; their spread axis (z) is vertical (up, or down if flip), so the palm normal (y) is
    horizontal and the object's near face is PALM_CLEARANCE_M along it. The grasp frame is
    FINGER_BELOW_M above the object's bottom (as low as the fingers allow). The approach pose
    is approach_distance back along x: the open fingers slide past the object's side, not into it.
    heading: the fingers' direction (world yaw, before azimuth_offset) instead of base → object, e.g. into
    a receptacle's opening.
    """
    centre = obj.world_T_center().translation
    base_heading = math.atan2(obj.y - base_pose.y, obj.x - base_pose.x) if heading is None else heading
    heading = base_heading + azimuth_offset
    x_axis = np.array([math.cos(heading), math.sin(heading), 0.0])
    z_axis = np.array([0.0, 0.0, -1.0 if flip else 1.0])
    y_axis = np.cross(z_axis, x_axis)
    R = np.column_stack([x_axis, y_axis, z_axis])
    offset = _footprint_half(obj, y_axis) + PALM_CLEARANCE_M
    height = obj.z + FINGER_BELOW_M[int(flip)]
    p = np.array([centre[0], centre[1], height]) - offset * y_axis
    grasp = pin.SE3(R, p)
    return pin.SE3(R, p - approach_distance * x_axis), grasp


GRASP_CANDIDATES: tuple[tuple[float, bool], ...] = tuple(
    (az, flip) for az in (0.0, -0.4, 0.4, -0.8, 0.8) for flip in (False, True)
)


def _arm_reach(robot: TiagoModel) -> tuple[np.ndarray, float]:
    """(shoulder position in the base frame, bound on the shoulder → grasp-frame distance over every in-limit q).

    The bound is exact in the sense of a proof, not a sample: the sum of the joint offsets from
    arm_1_joint down to the grasp frame (triangle inequality; arm_1 turns about an axis through the
    shoulder), plus half the span of any prismatic joint above the shoulder (the shoulder is taken at
    mid-range).
    """
    model = robot.model
    frame = model.frames[robot.frame_id(GRASP_FRAME)]
    shoulder_joint = model.frames[robot.frame_id(SHOULDER_FRAME)].parentJoint
    reach = float(np.linalg.norm(frame.placement.translation))
    path = joint_path(model, frame.parentJoint)
    shoulder_at = path.index(shoulder_joint)
    reach += sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in path[shoulder_at + 1:])
    for j in path[:shoulder_at]:
        if model.joints[j].shortname()[-2] == "P":
            idx = model.joints[j].idx_q
            reach += 0.5 * float(model.upperPositionLimit[idx] - model.lowerPositionLimit[idx])
    shoulder = robot.fk(robot.mid_configuration(), SHOULDER_FRAME).translation.copy()
    return shoulder, reach


def arm_reach(robot: TiagoModel) -> tuple[np.ndarray, float]:
    """(base_T_shoulder translation, the arm's reach bound in m), computed once per robot."""
    return robot.cached("grasp.arm_reach", _arm_reach)


def shoulder_distance(robot: TiagoModel, obj: GraspObject, base_pose: BasePose) -> float:
    """Distance (m) from the shoulder to the object's grasp point (box centre) seen from base_pose."""
    shoulder, _ = arm_reach(robot)
    local = base_pose.world_T_base().actInv(obj.world_T_center().translation)
    return float(np.linalg.norm(local - shoulder))


def holding(robot: TiagoModel, hold: Hold) -> TiagoModel:
    """The robot with its fingers at the hold's posture and the held box attached to the grasp frame."""
    size = tuple(max(s - 2 * HELD_MARGIN_M, 1e-4) for s in hold.obj.size_xyz)
    T = hold.grasp_T_object
    key = (f"hand:{hold.posture.key}|held:{hold.obj.name}:{size}:"
           f"{np.round(T.homogeneous, 6).tobytes().hex()}")
    return robot.variant(key, finger_joints(robot, hold.posture),
                         (Attached(hold.obj.name, GRASP_FRAME, T, coal.Box(*size)),))
