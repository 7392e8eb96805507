"""A robot's live state (joints, base pose, time, what it holds) and the validation of state messages."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from kinematics.grasp_poses import BasePose
from kinematics.robot import TiagoModel

from .errors import InvalidRobotStateError, TwinError
from .objects import MAX_COORD_M
from .times import parse_time

# A limit check that rejects 1e-9 of float noise would refuse real drivers' readings at a stop.
LIMIT_TOL = 1e-6
MESSAGE_KEYS = frozenset({"time", "joints", "base"})
BASE_KEYS = ("x", "y", "yaw")


@dataclass(frozen=True)
class JointSpec:
    """One joint a state message may set: its URDF limits (None for a continuous joint) and its unit."""

    name: str
    lower: float | None
    upper: float | None
    unit: str
    default: float


class JointTable:
    """The joints of one robot model that state messages address, by URDF name."""

    def __init__(self, specs: Mapping[str, JointSpec]) -> None:
        self.specs = dict(specs)

    @classmethod
    def of(cls, robot: TiagoModel) -> JointTable:
        """Every actuated joint of the full model (arm, torso, head, hand; the wheels are continuous)."""
        model = robot.full_model
        specs: dict[str, JointSpec] = {}
        for j in range(1, model.njoints):
            joint, name = model.joints[j], model.names[j]
            idx = joint.idx_q
            prismatic = joint.shortname().startswith("JointModelP")
            if joint.nq == 1:
                specs[name] = JointSpec(name, float(model.lowerPositionLimit[idx]), float(model.upperPositionLimit[idx]),
                                        "m" if prismatic else "rad", float(robot.locked_configuration[idx]))
            else:  # a continuous joint stored as (cos, sin): any angle is valid
                specs[name] = JointSpec(name, None, None, "rad", 0.0)
        return cls(specs)

    def defaults(self) -> dict[str, float]:
        """The value of every joint before any message (the model's locked configuration)."""
        return {n: s.default for n, s in self.specs.items()}

    def check(self, name: Any, value: Any) -> float:
        """`value` as a float if `name` is a joint and the value is finite and within its limits."""
        spec = self.specs.get(name) if isinstance(name, str) else None
        if spec is None:
            raise InvalidRobotStateError(f"unknown joint {name!r}; the robot's joints include "
                                         f"{', '.join(sorted(n for n in self.specs if not n.startswith('hand_'))[:14])}, "
                                         "and the hand_* joints")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidRobotStateError(f"joint {name!r} takes a number, not {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise InvalidRobotStateError(f"joint {name!r} must be finite, not {v}")
        if spec.lower is not None and not spec.lower - LIMIT_TOL <= v <= spec.upper + LIMIT_TOL:  # type: ignore[operator]
            raise InvalidRobotStateError(f"joint {name!r} = {v} is outside its URDF limits "
                                         f"[{spec.lower}, {spec.upper}] {spec.unit}")
        return v


@dataclass(frozen=True)
class RobotState:
    """A robot as the twin knows it: joint positions (URDF names), base pose in the home, time, what it holds."""

    robot: str
    time: float
    joints: Mapping[str, float] = field(default_factory=dict)
    base: BasePose = BasePose(0.0, 0.0, 0.0)
    held: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """The REST shape."""
        return {"robot": self.robot, "time": self.time, "joints": dict(self.joints),
                "base": {"x": self.base.x, "y": self.base.y, "yaw": self.base.yaw}, "held": self.held}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RobotState:
        """The inverse of `as_dict` (no validation: for states the twin wrote itself)."""
        b = d["base"]
        return cls(d["robot"], float(d["time"]), dict(d["joints"]), BasePose(b["x"], b["y"], b["yaw"]), d.get("held"))


@dataclass(frozen=True)
class StateUpdate:
    """A validated, possibly partial state message: only the given fields are set."""

    time: float | None
    joints: Mapping[str, float]
    base: Mapping[str, float]

    def applied_to(self, current: RobotState, now: float) -> RobotState:
        """`current` with this update merged in; the time defaults to `now` and may not go backwards."""
        t = self.time if self.time is not None else max(now, current.time)
        if t < current.time:
            raise InvalidRobotStateError(f"state time {t} is before the robot's current state time {current.time}; "
                                         "messages must arrive in time order")
        joints = {**current.joints, **self.joints}
        b = current.base
        base = BasePose(self.base.get("x", b.x), self.base.get("y", b.y),
                        math.atan2(math.sin(y := self.base.get("yaw", b.yaw)), math.cos(y)))
        return RobotState(current.robot, t, joints, base, current.held)


def parse_message(body: Any, table: JointTable) -> StateUpdate:
    """Validate a state message `{"time", "joints": {name: value}, "base": {"x", "y", "yaw"}}` (all optional)."""
    if not isinstance(body, Mapping):
        raise InvalidRobotStateError(f"a state message is a JSON object, not {type(body).__name__}")
    unknown = set(body) - MESSAGE_KEYS
    if unknown:
        raise InvalidRobotStateError(f"unknown field {sorted(unknown)[0]!r} in a state message; "
                                     "fields: time, joints, base")
    t = None
    if body.get("time") is not None:
        try:
            t = parse_time(body["time"], "time")
        except TwinError as exc:
            raise InvalidRobotStateError(str(exc)) from None
    joints_in = body.get("joints") or {}
    if not isinstance(joints_in, Mapping):
        raise InvalidRobotStateError("joints must be an object {name: value}")
    joints = {name: table.check(name, v) for name, v in joints_in.items()}
    base_in = body.get("base") or {}
    if not isinstance(base_in, Mapping):
        raise InvalidRobotStateError("base must be an object {x, y, yaw}")
    base: dict[str, float] = {}
    for k, v in base_in.items():
        if k not in BASE_KEYS:
            raise InvalidRobotStateError(f"unknown base field {k!r}; fields: x, y, yaw")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise InvalidRobotStateError(f"base.{k} must be a finite number, not {v!r}")
        limit = 1e3 if k == "yaw" else MAX_COORD_M
        if abs(float(v)) > limit:
            raise InvalidRobotStateError(f"base.{k} = {v} is outside ±{limit} ({'rad' if k == 'yaw' else 'm'})")
        base[k] = float(v)
    return StateUpdate(t, joints, base)
