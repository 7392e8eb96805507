"""The Hey5 hand: its finger coupling read from the URDF, postures, and closing the fingers to contact by coal distance.

The URDF couples 3 motors (thumb, index, middle-ring-little) to the finger joints through
`tiago_transmissions/Hey5Reducer` transmissions, which Pinocchio ignores. Read here as
joint = clamp(mechanicalReduction · motor, max(saturationLower, joint lower), min(saturationUpper, joint upper))
with the motor between 0 (open, fingers extended) and its URDF upper limit. `deadBandUpper` is not
modelled (an assumption about PAL's reducer; it changes when a flexor starts, not where it can go).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET  # the URDF is a trusted, packaged file
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from kinematics.errors import InvalidArgumentError
from kinematics.robot import TiagoModel

MOTORS: tuple[str, ...] = ("hand_thumb_joint", "hand_index_joint", "hand_mrl_joint")
CONTACT_M = 0.001  # the fingers stop when this close to the object: contact, found by coal distance
BISECTION_STEPS = 12


@dataclass(frozen=True)
class Coupling:
    """One finger joint driven by one motor."""

    joint: str
    motor: str
    reduction: float
    lower: float
    upper: float

    def value(self, motor_position: float) -> float:
        """The joint's angle for a motor position."""
        return min(max(self.reduction * motor_position, self.lower), self.upper)


@dataclass(frozen=True)
class HandPosture:
    """How far each motor is closed, 0 (open) … 1 (its upper limit), in MOTORS order."""

    closure: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if len(self.closure) != len(MOTORS) or not all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in self.closure):
            raise InvalidArgumentError(f"closure must be {len(MOTORS)} values in [0, 1]")

    @property
    def key(self) -> str:
        """A stable cache key (closures to 1e-4)."""
        return ",".join(f"{c:.4f}" for c in self.closure)


OPEN = HandPosture()


def _couplings(robot: TiagoModel) -> tuple[Coupling, ...]:
    root = ET.parse(robot.urdf_path).getroot()
    model = robot.full_model
    out = []
    for t in root.findall("transmission"):
        kind = (t.findtext("type") or "").strip()
        joint, actuator = t.find("joint"), t.find("actuator")
        if not kind.endswith("Hey5Reducer") or joint is None or actuator is None:
            continue
        name, motor = joint.get("name", ""), actuator.get("name", "").replace("_motor", "_joint")
        if motor not in MOTORS or not model.existJointName(name):
            continue
        idx = model.joints[model.getJointId(name)].idx_q
        lo = max(float(joint.findtext("saturationLower") or "-inf"), float(model.lowerPositionLimit[idx]))
        hi = min(float(joint.findtext("saturationUpper") or "inf"), float(model.upperPositionLimit[idx]))
        out.append(Coupling(name, motor, float(actuator.findtext("mechanicalReduction") or "1"), lo, hi))
    return tuple(out)


def couplings(robot: TiagoModel) -> tuple[Coupling, ...]:
    """The Hey5Reducer couplings of the robot's URDF (read once per robot)."""
    return robot.cached("hand.couplings", _couplings)


def _motor_upper(robot: TiagoModel, motor: str) -> float:
    model = robot.full_model
    return float(model.upperPositionLimit[model.joints[model.getJointId(motor)].idx_q])


def finger_joints(robot: TiagoModel, posture: HandPosture) -> dict[str, float]:
    """The finger joint angles of a posture (motors at closure × their upper limit)."""
    motor = {m: c * _motor_upper(robot, m) for m, c in zip(MOTORS, posture.closure)}
    return {c.joint: c.value(motor[c.motor]) for c in couplings(robot)}


def posed(robot: TiagoModel, posture: HandPosture) -> TiagoModel:
    """The robot with its fingers locked at `posture` (a `TiagoModel.variant`, built once per posture)."""
    return robot.variant(f"hand:{posture.key}", finger_joints(robot, posture))


@dataclass(frozen=True)
class Closing:
    """Outcome of close_to_contact: the posture, per motor the finger link touching (or None) and its distance."""

    posture: HandPosture
    touching: tuple[str | None, str | None, str | None]
    distance_m: tuple[float, float, float]

    @property
    def contacts(self) -> tuple[str, ...]:
        """Links in contact with the object."""
        return tuple(t for t in self.touching if t is not None)


def _group_geometries(robot: TiagoModel) -> dict[str, list[int]]:
    """Per motor, the full collision model's geometries its couplings move."""
    model, gm = robot.full_model, robot.full_collision_model
    out: dict[str, list[int]] = {m: [] for m in MOTORS}
    joint_motor = {model.getJointId(c.joint): c.motor for c in couplings(robot)}
    for i, g in enumerate(gm.geometryObjects):
        j = g.parentJoint
        while j > 0:
            if j in joint_motor:
                out[joint_motor[j]].append(i)
                break
            j = model.parents[j]
    return out


def close_to_contact(robot: TiagoModel, world_T_base: pin.SE3, q: np.ndarray, obj_shape: coal.CollisionGeometry,
                     world_T_obj: pin.SE3, *, start: HandPosture = OPEN) -> Closing:
    """Close each motor from `start` until its fingers come within CONTACT_M of the object (coal distance).

    Per motor, bisection on the closure for the boundary distance = CONTACT_M (the fingers close
    monotonically onto the object); a motor whose fingers never come that close closes fully and
    touches nothing. The arm is at chain configuration q, the base at world_T_base.
    """
    model, gm = robot.full_model, robot.full_collision_model
    data, gdata = model.createData(), pin.GeometryData(gm)
    groups = robot.cached("hand.groups", _group_geometries)
    q_arm = robot.full_configuration(q)
    base_T_obj = world_T_base.actInv(world_T_obj)
    T_obj = coal.Transform3s(base_T_obj.rotation, base_T_obj.translation)
    req = coal.DistanceRequest()
    closure = list(start.closure)

    def distance(k: int, c: float) -> tuple[float, str]:
        trial = list(closure)
        trial[k] = c
        qf = q_arm.copy()
        for name, value in finger_joints(robot, HandPosture(tuple(trial))).items():  # type: ignore[arg-type]
            qf[model.joints[model.getJointId(name)].idx_q] = value
        pin.updateGeometryPlacements(model, data, gm, gdata, qf)
        best, link = math.inf, ""
        for i in groups[MOTORS[k]]:
            M = gdata.oMg[i]
            res = coal.DistanceResult()
            d = coal.distance(gm.geometryObjects[i].geometry, coal.Transform3s(M.rotation, M.translation),
                              obj_shape, T_obj, req, res)
            if d < best:
                best, link = d, model.frames[gm.geometryObjects[i].parentFrame].name
        return best, link

    touching: list[str | None] = [None, None, None]
    dist = [math.inf, math.inf, math.inf]
    for k in range(len(MOTORS)):
        lo, hi = closure[k], 1.0
        d_hi, link_hi = distance(k, hi)
        if d_hi > CONTACT_M:
            closure[k], dist[k] = hi, d_hi
            continue
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            if distance(k, mid)[0] > CONTACT_M:
                lo = mid
            else:
                hi = mid
        closure[k] = lo
        dist[k], touching[k] = distance(k, lo)
    return Closing(HandPosture(tuple(closure)), tuple(touching), tuple(dist))  # type: ignore[arg-type]
