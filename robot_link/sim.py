"""A simulated TIAGo in plain Python: joint trajectories at 100 Hz within the URDF limits, a base that
drives to its goals at TIAGo's speeds, AMCL poses at 1 Hz (optionally noisy), and the Hey5 hand.

Time is the caller's: `step(dt)` advances the robot by dt seconds of its own clock, so the same core
runs inside a ROS node (driven by a 100 Hz timer) and in-process (driven by a loop, or faster).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any, Sequence

from .tiago import (ARM_HOME, ARM_JOINTS, BASE_ANGULAR_RAD_S, BASE_LINEAR_M_S, HAND_JOINTS, HAND_OPEN,
                    HEAD_JOINTS, TORSO_JOINTS, Limit, wrap)

RATE_HZ = 100.0
AMCL_PERIOD_S = 1.0
ODOM_EVERY = 2  # odometry at 50 Hz
GOAL_TOLERANCE_M = 0.002
GOAL_TOLERANCE_RAD = 0.01


class CommandError(ValueError):
    """A command the simulated robot refuses (unknown joint, no points, times not increasing, bad goal)."""


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: x, y (m), yaw (rad)."""

    x: float
    y: float
    yaw: float

    def compose(self, other: "Pose2D") -> "Pose2D":
        """self ∘ other (other expressed in self's frame)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y, wrap(self.yaw + other.yaw))

    def inverse(self) -> "Pose2D":
        """The pose that composes with self to the identity."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, wrap(-self.yaw))

    def as_dict(self) -> dict[str, float]:
        return {"x": self.x, "y": self.y, "yaw": self.yaw}


@dataclass
class _Segment:
    """A running joint trajectory: knot times (s, from its start) and positions, per joint."""

    joints: tuple[str, ...]
    times: list[float]
    positions: list[list[float]]
    started: float

    def at(self, t: float) -> list[float]:
        """Positions at robot time t: linear between knots (the knots are the 100 Hz samples of a quintic)."""
        rel = t - self.started
        times, pos = self.times, self.positions
        if rel <= times[0]:
            return list(pos[0])
        if rel >= times[-1]:
            return list(pos[-1])
        lo, hi = 0, len(times) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if times[mid] <= rel:
                lo = mid
            else:
                hi = mid
        f = (rel - times[lo]) / (times[hi] - times[lo])
        return [a + f * (b - a) for a, b in zip(pos[lo], pos[hi])]

    def done(self, t: float) -> bool:
        return t - self.started >= self.times[-1]


@dataclass
class SimTiago:
    """TIAGo's simulated state and controllers; `map_T_odom` is where odometry started in the map."""

    limits: dict[str, Limit]
    map_T_odom: Pose2D = Pose2D(0.0, 0.0, 0.0)
    amcl_noise_m: float = 0.0
    amcl_noise_rad: float = 0.0
    seed: int = 0
    time: float = 0.0
    joints: dict[str, float] = field(default_factory=dict)
    odom_T_base: Pose2D = Pose2D(0.0, 0.0, 0.0)
    velocity: tuple[float, float] = (0.0, 0.0)  # forward m/s, yaw rad/s
    goal: Pose2D | None = None
    _segments: dict[str, _Segment] = field(default_factory=dict)
    _last_amcl: float = -math.inf
    _rng: random.Random = field(default_factory=random.Random)

    def __post_init__(self) -> None:
        self._rng.seed(self.seed)
        defaults = dict(zip(ARM_JOINTS, ARM_HOME)) | dict.fromkeys(TORSO_JOINTS + HEAD_JOINTS, 0.0) \
            | dict(zip(HAND_JOINTS, HAND_OPEN))
        for name, value in defaults.items():
            self.joints.setdefault(name, self._limit(name).clip(value))

    @classmethod
    def at(cls, limits: dict[str, Limit], map_T_base: Pose2D, **kw: Any) -> "SimTiago":
        """A robot standing at `map_T_base` (odometry starts there)."""
        return cls(limits, map_T_odom=map_T_base, **kw)

    def _limit(self, name: str) -> Limit:
        try:
            return self.limits[name]
        except KeyError:
            raise CommandError(f"unknown joint {name!r}") from None

    # --- commands --------------------------------------------------------------------------------
    def follow(self, joint_names: Sequence[str], points: Sequence[dict[str, Any]]) -> None:
        """Start a JointTrajectory (points: positions, time_from_start in s); it replaces what these joints ran.

        Positions outside the URDF limits are clamped; the speed between knots is capped at each joint's
        velocity limit by stretching the timing, as a controller does that cannot go faster.
        """
        names = tuple(joint_names)
        if not names or len(set(names)) != len(names):
            raise CommandError("a trajectory needs distinct joint names")
        limits = [self._limit(n) for n in names]
        if not points:
            raise CommandError("a trajectory needs at least one point")
        times, positions = [0.0], [[self.joints[n] for n in names]]
        previous = 0.0
        for i, p in enumerate(points):
            q = [float(v) for v in p["positions"]]
            t = float(p["time_from_start"])
            if len(q) != len(names) or not all(math.isfinite(v) for v in q):
                raise CommandError(f"point {i}: {len(names)} finite positions expected")
            if not math.isfinite(t) or t < previous or (t == previous and i > 0):
                raise CommandError(f"point {i}: time_from_start must increase")
            previous = t
            q = [lim.clip(v) for lim, v in zip(limits, q)]
            slowest = max(abs(b - a) / lim.velocity for a, b, lim in zip(positions[-1], q, limits))
            gap = t - (times[-1] if i else 0.0)
            times.append(times[-1] + max(gap, slowest, 1e-6))
            positions.append(q)
        for n in names:  # a new trajectory preempts any running one on the same joints
            for key in [k for k, s in self._segments.items() if n in s.joints]:
                del self._segments[key]
        self._segments[names[0]] = _Segment(names, times, positions, self.time)

    def move_base(self, goal: Pose2D) -> None:
        """Drive to a map goal: turn towards it, drive straight, turn to its heading."""
        if not all(math.isfinite(v) for v in (goal.x, goal.y, goal.yaw)):
            raise CommandError("the base goal must be finite")
        self.goal = goal

    # --- the clock -------------------------------------------------------------------------------
    def step(self, dt: float = 1.0 / RATE_HZ) -> None:
        """Advance the robot by dt seconds."""
        self.time += dt
        for key, seg in list(self._segments.items()):
            for n, v in zip(seg.joints, seg.at(self.time)):
                self.joints[n] = v
            if seg.done(self.time):
                del self._segments[key]
        self._drive(dt)

    def _drive(self, dt: float) -> None:
        if self.goal is None:
            self.velocity = (0.0, 0.0)
            return
        here = self.map_T_base
        dx, dy = self.goal.x - here.x, self.goal.y - here.y
        dist = math.hypot(dx, dy)
        if dist > GOAL_TOLERANCE_M:
            heading = wrap(math.atan2(dy, dx) - here.yaw)
            if abs(heading) > 0.05:
                self._move(0.0, heading, dt)
            else:
                self._move(min(dist, BASE_LINEAR_M_S * dt), heading, dt)
            return
        turn = wrap(self.goal.yaw - here.yaw)
        if abs(turn) > GOAL_TOLERANCE_RAD:
            self._move(0.0, turn, dt)
            return
        self.goal = None
        self.velocity = (0.0, 0.0)

    def _move(self, forward_m: float, turn_rad: float, dt: float) -> None:
        turn = max(-BASE_ANGULAR_RAD_S * dt, min(BASE_ANGULAR_RAD_S * dt, turn_rad))
        self.odom_T_base = self.odom_T_base.compose(Pose2D(forward_m, 0.0, turn))
        self.velocity = (forward_m / dt, turn / dt)

    # --- what it reports -------------------------------------------------------------------------
    @property
    def map_T_base(self) -> Pose2D:
        """The true base pose in the map."""
        return self.map_T_odom.compose(self.odom_T_base)

    @property
    def moving(self) -> bool:
        """Whether a trajectory runs or the base has a goal."""
        return bool(self._segments) or self.goal is not None

    def odom_due(self, tick: int) -> bool:
        """Whether odometry is due at the tick-th 100 Hz step (50 Hz)."""
        return tick % ODOM_EVERY == 0

    def amcl_due(self, tick: int) -> bool:
        """Whether an AMCL pose is due (1 Hz, on an odometry tick: AMCL's pose is at an odometry stamp); marks it
        published."""
        if self.odom_due(tick) and self.time - self._last_amcl >= AMCL_PERIOD_S - 1e-9:
            self._last_amcl = self.time
            return True
        return False

    def amcl_pose(self) -> Pose2D:
        """AMCL's estimate: the true map pose plus Gaussian noise of the configured size."""
        p = self.map_T_base
        g = self._rng.gauss
        return Pose2D(p.x + g(0.0, self.amcl_noise_m) if self.amcl_noise_m else p.x,
                      p.y + g(0.0, self.amcl_noise_m) if self.amcl_noise_m else p.y,
                      wrap(p.yaw + g(0.0, self.amcl_noise_rad)) if self.amcl_noise_rad else p.yaw)
