"""A robot's body in the home from its joint state: FK-posed part boxes, the tool frame, the hand's closure."""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from typing import TypeVar

import numpy as np
import pinocchio as pin

from kinematics.grasp_poses import GRASP_FRAME, BasePose
from kinematics.robot import TiagoModel

from .objects import Pose, Size

# The Hey5's three actuated joints; the others follow them (mimic joints on the real robot).
HAND_ACTUATED = ("hand_index_joint", "hand_mrl_joint", "hand_thumb_joint")
CLOSED_AT = 0.5  # mean closure (0 open .. 1 fully closed) from which the hand counts as grasping
GRASP_TOL_M = 0.03  # the grasp point may lie this far outside an object's box and still take hold of it


T = TypeVar("T")


def part_of(geometry: str, joint: str) -> str:
    """The body part a collision geometry belongs to: hand, arm_1..arm_7, head, torso or base."""
    if geometry.startswith("hand_"):
        return "hand"
    if joint.startswith("arm_"):
        return joint[: -len("_joint")]
    if joint.startswith("head_"):
        return "head"
    if joint.startswith("torso") or geometry.startswith("torso"):
        return "torso"
    return "base"


class RobotBody:
    """TIAGo's collision geometry grouped into parts, posed by full-model FK for a joint state."""

    def __init__(self, robot: TiagoModel) -> None:
        self.robot = robot
        self.model = robot.full_model
        self._data = self.model.createData()
        self._lock = threading.Lock()  # one scratch `data` per body
        self._grasp_frame = self.model.getFrameId(GRASP_FRAME)
        corners: list[np.ndarray] = []
        joints: list[int] = []
        parts: list[str] = []
        for g in robot.full_collision_model.geometryObjects:
            if self.model.names[g.parentJoint].startswith("hand_"):
                continue  # fingers: the hand's safety box (on the wrist) already envelops them
            shape = g.geometry
            shape.computeLocalAABB()
            lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
            box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            corners.append(box @ g.placement.rotation.T + g.placement.translation)  # in the parent joint's frame
            joints += [g.parentJoint] * 8
            parts += [part_of(g.name, self.model.names[g.parentJoint])] * 8
        self.parts: tuple[str, ...] = tuple(dict.fromkeys(parts))
        part_index = np.array([self.parts.index(p) for p in parts])
        order = np.argsort(part_index, kind="stable")  # corners grouped by part, for reduceat
        self._corners = np.concatenate(corners)[order]
        self._joints = sorted(set(joints))  # the joints that carry geometry, in model order
        self._joint_of = np.array([self._joints.index(j) for j in joints])[order]
        self._starts = np.searchsorted(part_index[order], np.arange(len(self.parts)))
        self._idx_q = {self.model.names[j]: (self.model.joints[j].idx_q, self.model.joints[j].nq)
                       for j in range(1, self.model.njoints)}

    def configuration(self, joints: Mapping[str, float]) -> np.ndarray:
        """The full-model configuration for joint values by name (others at the model's locked values)."""
        q = self.robot.locked_configuration.copy()
        for name, v in joints.items():
            idx, nq = self._idx_q[name]
            if nq == 1:
                q[idx] = v
            else:
                q[idx], q[idx + 1] = math.cos(v), math.sin(v)
        return q

    def pose(self, joints: Mapping[str, float], base: BasePose) -> tuple[dict[str, tuple[Pose, Size]], pin.SE3]:
        """World-aligned boxes (bottom-centre pose, size) of every part, and world_T_grasp (the grasp frame)."""
        q = self.configuration(joints)
        world_T_base = base.world_T_base()
        with self._lock:
            pin.forwardKinematics(self.model, self._data, q)
            placements = [self._data.oMi[j] for j in self._joints]
            rot = np.array([m.rotation for m in placements])
            trans = np.array([m.translation for m in placements])
            base_T_grasp = pin.updateFramePlacement(self.model, self._data, self._grasp_frame).copy()
        j = self._joint_of
        points = np.einsum("nij,nj->ni", rot[j], self._corners) + trans[j]
        points = points @ world_T_base.rotation.T + world_T_base.translation
        lo = np.minimum.reduceat(points, self._starts).tolist()
        hi = np.maximum.reduceat(points, self._starts).tolist()
        boxes: dict[str, tuple[Pose, Size]] = {}
        for part, a, b in zip(self.parts, lo, hi):
            # FK of finite joint values is finite: the values need no re-validation
            boxes[part] = (_trusted(Pose, x=(a[0] + b[0]) / 2, y=(a[1] + b[1]) / 2, z=a[2], yaw=0.0),
                           _trusted(Size, x=max(b[0] - a[0], 1e-3), y=max(b[1] - a[1], 1e-3), z=max(b[2] - a[2], 1e-3)))
        return boxes, world_T_base * base_T_grasp


def _trusted(cls: type[T], **values: float) -> T:
    """A frozen value built without its validation (for values computed, not received)."""
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    return obj


def hand_closure(joints: Mapping[str, float], robot: TiagoModel) -> float:
    """How closed the hand is: the mean of its actuated joints' positions as fractions of their upper limits."""
    model = robot.full_model
    fractions = []
    for name in HAND_ACTUATED:
        upper = model.upperPositionLimit[model.joints[model.getJointId(name)].idx_q]
        fractions.append(min(1.0, max(0.0, joints.get(name, 0.0) / upper)))
    return sum(fractions) / len(fractions)


def object_frame(pose: Pose) -> pin.SE3:
    """world_T_object: an object's bottom-centre pose with its yaw."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return pin.SE3(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([pose.x, pose.y, pose.z]))


def planar_pose(world_T_object: pin.SE3) -> Pose:
    """The twin's pose (position, yaw about z) of a frame; roll and pitch are not represented."""
    r, t = world_T_object.rotation, world_T_object.translation
    return Pose(float(t[0]), float(t[1]), float(t[2]), math.atan2(r[1, 0], r[0, 0]))


def grasp_point_in(world_T_grasp: pin.SE3, pose: Pose, size: Size, tol: float = GRASP_TOL_M) -> bool:
    """Whether the grasp point lies within an object's box grown by `tol`."""
    local = object_frame(pose).actInv(world_T_grasp.translation)
    return (abs(local[0]) <= size.x / 2 + tol and abs(local[1]) <= size.y / 2 + tol
            and -tol <= local[2] <= size.z + tol)
