"""TIAGo robot model: full Pinocchio model, reduced arm chain, limits and forward kinematics."""

from __future__ import annotations

import copy
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import example_robot_data as erd
import numpy as np
import pinocchio as pin

from kinematics.chain import SerialChain
from kinematics.errors import InvalidConfigurationError, UnknownFrameError, UnknownJointError

ARM_JOINTS: tuple[str, ...] = tuple(f"arm_{i}_joint" for i in range(1, 8))
TORSO_JOINT = "torso_lift_joint"
TOOL_FRAME = "arm_tool_link"
# The paper's joint-motion weights ω_k for arm_1..arm_7; the torso (if used) moves the whole arm, so it
# gets the shoulder's weight.
ARM_MOTION_WEIGHTS: tuple[float, ...] = (1.0, 0.5, 0.5, 0.1, 0.1, 0.1, 0.1)
TORSO_MOTION_WEIGHT = 1.0


def solidify(geometry_model: pin.GeometryModel) -> int:
    """Replace every mesh of a geometry model by its convex hull, in place; returns how many were replaced.

    coal treats a mesh as a surface: a body wholly inside a link's mesh touches no triangle and is not
    reported. A convex hull is a solid for coal (GJK/EPA: inside means collision, signed distance < 0),
    and it contains the mesh, so a collision of the mesh is always one of the hull (docs/kinematics.md).
    """
    replaced = 0
    for g in geometry_model.geometryObjects:
        if isinstance(g.geometry, coal.BVHModelBase):
            g.geometry.buildConvexHull(True, "Qt")
            g.geometry = g.geometry.convex
            replaced += 1
    return replaced


ATTACHED_PREFIX = "attached:"  # geometry names of bodies attached to the robot (a held object)


@dataclass(frozen=True)
class Attached:
    """A rigid body attached to a robot frame: name, frame, frame_T_body, coal shape (in the body's frame)."""

    name: str
    frame: str
    frame_T_body: pin.SE3
    shape: coal.CollisionGeometry


@dataclass(frozen=True)
class JointLimits:
    """Position and velocity limits of the chain's joints, in chain order."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    @property
    def mid(self) -> np.ndarray:
        """Middle of each joint range."""
        return 0.5 * (self.lower + self.upper)

    @property
    def span(self) -> np.ndarray:
        """Width of each joint range."""
        return self.upper - self.lower

    def contains(self, q: np.ndarray, eps: float = 1e-9) -> bool:
        """True if every joint of q is within its limits (eps tolerance)."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - eps) and np.all(q <= self.upper + eps))

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q clamped into the limits."""
        return np.clip(q, self.lower, self.upper)


def world_T_base(x: float, y: float, yaw: float) -> pin.SE3:
    """Planar base pose in the home (x, y in m, yaw in rad about world z) as an SE3."""
    c, s = np.cos(yaw), np.sin(yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return pin.SE3(rotation, np.array([x, y, 0.0]))


def as_se3(pose: pin.SE3 | np.ndarray) -> pin.SE3:
    """A pin.SE3 from a pin.SE3 or a 4x4 homogeneous matrix (no validation)."""
    if isinstance(pose, pin.SE3):
        return pose
    matrix = np.asarray(pose, dtype=float)
    return pin.SE3(matrix[:3, :3].copy(), matrix[:3, 3].copy())


class TiagoModel:
    """TIAGo from example-robot-data: full model, arm chain arm_1..arm_7 (+ optional torso) → arm_tool_link.

    Frames: the model's root is `base_footprint` (on the ground, under the base centre), so every
    placement returned by `fk` is `base_T_<frame>`; compose with `world_T_base(x, y, yaw)` for the home.
    Joints not in the chain are locked at `locked_configuration` (neutral; torso at `torso_height`).
    Collision meshes are replaced by their convex hulls (`solidify`) unless solid=False.
    """

    def __init__(self, *, with_torso: bool = False, torso_height: float = 0.0, variant: str = "tiago",
                 solid: bool = True) -> None:
        robot = erd.load(variant)
        self.urdf_path: Path = Path(robot.urdf) if hasattr(robot, "urdf") else Path()
        self.full_model: pin.Model = robot.model
        self.full_collision_model: pin.GeometryModel = robot.collision_model
        self.full_visual_model: pin.GeometryModel = robot.visual_model
        self.with_torso = with_torso
        self.joint_names: tuple[str, ...] = ((TORSO_JOINT,) if with_torso else ()) + ARM_JOINTS
        self.tool_frame = TOOL_FRAME

        torso_id = self._full_joint_id(TORSO_JOINT)
        torso_lo = self.full_model.lowerPositionLimit[self.full_model.joints[torso_id].idx_q]
        torso_hi = self.full_model.upperPositionLimit[self.full_model.joints[torso_id].idx_q]
        if not torso_lo <= torso_height <= torso_hi:
            raise InvalidConfigurationError(f"torso_height {torso_height} outside [{torso_lo}, {torso_hi}] m")
        locked = pin.neutral(self.full_model)
        locked[self.full_model.joints[torso_id].idx_q] = torso_height
        self.locked_configuration: np.ndarray = locked

        # before reduction, so the reduced model shares the hulls; solid=False keeps the surface meshes (to compare)
        self.solid_meshes = solidify(self.full_collision_model) if solid else 0
        kept = {self._full_joint_id(name) for name in self.joint_names}
        self._to_lock = [j for j in range(1, self.full_model.njoints) if j not in kept]
        self._reduce(())
        self.nq: int = self.model.nq
        self._chain_idx_q = np.array(
            [self.full_model.joints[self._full_joint_id(n)].idx_q for n in self.joint_names]
        )
        self.limits = JointLimits(
            names=self.joint_names,
            lower=self.model.lowerPositionLimit.copy(),
            upper=self.model.upperPositionLimit.copy(),
            velocity=self.model.velocityLimit.copy(),
        )
        arm_weights = np.array(ARM_MOTION_WEIGHTS)
        self.motion_weights: np.ndarray = (
            np.concatenate([[TORSO_MOTION_WEIGHT], arm_weights]) if with_torso else arm_weights
        )
        self.tool_frame_id: int = self.frame_id(TOOL_FRAME)
        self.chain: SerialChain = SerialChain.from_model(self.model, self.tool_frame_id)
        # Data derived from the model once and reused by every call (collision geometry and self-collision
        # pairs, the arm's reach bound, chains to other frames): see `cached`.
        self._cache: dict[str, Any] = {}
        self._cache_lock = threading.RLock()

    def _reduce(self, attached: Sequence[Attached]) -> None:
        """The reduced model at locked_configuration, its collision model (plus attached bodies) and scratch data."""
        self.model, (self.collision_model,) = pin.buildReducedModel(
            self.full_model, [self.full_collision_model], self._to_lock, self.locked_configuration
        )
        for a in attached:
            fid = self.model.getFrameId(a.frame)
            frame = self.model.frames[fid]
            self.collision_model.addGeometryObject(pin.GeometryObject(
                f"{ATTACHED_PREFIX}{a.name}", frame.parentJoint, fid, frame.placement * a.frame_T_body, a.shape))
        self.data = self.model.createData()
        self.lock = threading.RLock()  # guards self.data, the scratch data every fk call shares

    def variant(self, key: str, joint_values: Mapping[str, float], attached: Sequence[Attached] = ()) -> "TiagoModel":
        """The same robot with some locked joints (e.g. the fingers) at joint_values and rigid bodies attached
        to frames (e.g. a held object), built once per key and kept on this model.

        The chain, limits and weights are the same; only where the locked links and attached bodies sit
        changes, so collision data (`robot_geometry.robot_geometry`) is per variant.
        """
        def build(base: "TiagoModel") -> "TiagoModel":
            v = copy.copy(base)
            locked = base.locked_configuration.copy()
            for name, value in joint_values.items():
                jid = base._full_joint_id(name)
                if jid in {base._full_joint_id(n) for n in base.joint_names}:
                    raise InvalidConfigurationError(f"joint {name!r} is in the chain: a variant sets locked joints only")
                locked[base.full_model.joints[jid].idx_q] = value
            v.locked_configuration = locked
            v._reduce(attached)
            v._cache, v._cache_lock = {}, threading.RLock()
            return v
        return self.cached(f"variant:{key}", build)

    def cached(self, key: str, build):  # type: ignore[no-untyped-def]
        """self-owned memo: build(self) on first use of key, then the same object (thread-safe; no global state)."""
        try:
            return self._cache[key]
        except KeyError:
            with self._cache_lock:
                if key not in self._cache:
                    self._cache[key] = build(self)
                return self._cache[key]

    # --- names ---------------------------------------------------------------------------------
    def _full_joint_id(self, name: str) -> int:
        if not self.full_model.existJointName(name):
            raise UnknownJointError(f"unknown joint {name!r} in the TIAGo model")
        return self.full_model.getJointId(name)

    def frame_id(self, name: str) -> int:
        """Index of a frame (link or joint frame) of the reduced model; UnknownFrameError if absent."""
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise UnknownFrameError(f"unknown frame {name!r} in the TIAGo model")
        return self.model.getFrameId(name)

    def joint_index(self, name: str) -> int:
        """Position of a joint in the chain's configuration vector; UnknownJointError if not in the chain."""
        if name not in self.joint_names:
            raise UnknownJointError(f"joint {name!r} is not in the chain {self.joint_names}")
        return self.joint_names.index(name)

    # --- configurations -------------------------------------------------------------------------
    def check_configuration(self, q: np.ndarray, *, within_limits: bool = True) -> np.ndarray:
        """q as a float array of the chain's size; InvalidConfigurationError if wrong size, non-finite or out of limits."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.nq,):
            raise InvalidConfigurationError(f"expected {self.nq} joint values {self.joint_names}, got {q.size}")
        if not np.all(np.isfinite(q)):
            raise InvalidConfigurationError("joint vector contains NaN or inf")
        if within_limits and not self.limits.contains(q, eps=1e-7):
            raise InvalidConfigurationError("joint vector outside the URDF limits")
        return q

    def mid_configuration(self) -> np.ndarray:
        """Middle of each chain joint's range (the bench's seed)."""
        return self.limits.mid.copy()

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """Uniform random chain configuration within the limits."""
        return rng.uniform(self.limits.lower, self.limits.upper)

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Full-model configuration with the chain at q and every other joint at its locked value."""
        q_full = self.locked_configuration.copy()
        q_full[self._chain_idx_q] = self.check_configuration(q, within_limits=False)
        return q_full

    def motion_cost(self, q: np.ndarray, seed: np.ndarray) -> float:
        """The paper's weighted joint motion Σ[ω_k(θ_k − seed_k)]²."""
        return float(np.sum((self.motion_weights * (np.asarray(q) - np.asarray(seed))) ** 2))

    # --- kinematics -----------------------------------------------------------------------------
    def fk(self, q: np.ndarray, frame: str = TOOL_FRAME) -> pin.SE3:
        """base_T_frame for chain configuration q (any frame of the model)."""
        fid = self.frame_id(frame)
        q = self.check_configuration(q, within_limits=False)
        with self.lock:
            pin.forwardKinematics(self.model, self.data, q)
            return pin.updateFramePlacement(self.model, self.data, fid).copy()

    def base_T_tool(self, q: np.ndarray) -> pin.SE3:
        """base_T_arm_tool_link for chain configuration q."""
        return self.fk(q, TOOL_FRAME)

    def world_T_frame(self, world_T_base_: pin.SE3, q: np.ndarray, frame: str = TOOL_FRAME) -> pin.SE3:
        """world_T_frame = world_T_base · base_T_frame(q)."""
        return world_T_base_ * self.fk(q, frame)

    def fk_full(self, q_full: np.ndarray, frame: str) -> pin.SE3:
        """base_T_frame on the full model (all 48 joints) for a full configuration q_full."""
        if not isinstance(frame, str) or not self.full_model.existFrame(frame):
            raise UnknownFrameError(f"unknown frame {frame!r} in the TIAGo model")
        q_full = np.asarray(q_full, dtype=float)
        if q_full.shape != (self.full_model.nq,):
            raise InvalidConfigurationError(f"expected {self.full_model.nq} values, got {q_full.size}")
        data = self.full_model.createData()
        pin.forwardKinematics(self.full_model, data, q_full)
        return pin.updateFramePlacement(self.full_model, data, self.full_model.getFrameId(frame)).copy()
