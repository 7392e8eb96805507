"""Commands to a home's robot and their status, judged from the robot's reported state.

A command is queued, claimed by the robot's bridge (`sent`), and ends `done` when the reported state
reaches its target within the stated tolerances after its nominal duration, `failed` when the bridge
reports a failure or the robot stops reporting (bridge or ROS master gone), or `timed_out`.
Plain Python and thread-safe; the API's router and the job runner drive it.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .errors import InvalidCommandError, UnknownCommandError

STATUSES = ("queued", "sent", "done", "failed", "timed_out", "cancelled")
TERMINAL = frozenset({"done", "failed", "timed_out", "cancelled"})
TRAJECTORY_KINDS = {"arm_trajectory": "arm", "torso_trajectory": "torso", "head_trajectory": "head"}
KINDS = (*TRAJECTORY_KINDS, "move_base", "gripper")

# TIAGo's Hey5 hand: the actuated joints and the open / closed postures the twin commands and checks (rad)
HAND_JOINTS = ("hand_thumb_joint", "hand_index_joint", "hand_mrl_joint")
HAND_POSTURES = {False: (0.0, 0.0, 0.0), True: (2.37, 2.37, 3.5)}
HAND_TIME_S = 1.0

JOINT_TOLERANCE = 0.02  # rad (m for the torso): reported vs commanded final position
HAND_TOLERANCE = 0.05  # rad
BASE_TOLERANCE_M = 0.05
BASE_TOLERANCE_RAD = 0.05
BASE_SPEED_M_S = 0.25  # for a goal's default time-out: slower than TIAGo drives, to leave a margin
STILL_S = 0.1  # a base that moved less than STILL_M / STILL_RAD over this long has stopped
STILL_M = 1e-3
STILL_RAD = 1e-3
STALE_S = 3.0  # a sent command fails if no state arrives for this long
MAX_POINTS = 10_000
MAX_SAMPLES = 60_000  # observed states kept per robot (10 min at 100 Hz) for the consistency report


@dataclass
class Sample:
    """One reported robot state as the twin observed it: robot time, twin receipt time, joints, base."""

    time: float
    received: float
    joints: Mapping[str, float]
    base: tuple[float, float, float]


@dataclass
class Command:
    """A command and its life: kind, target, tolerances, status with reason, and when each change happened."""

    id: str
    home: str
    robot: str
    kind: str
    body: dict[str, Any]
    duration_s: float
    timeout_s: float
    tolerance: dict[str, float]
    status: str = "queued"
    reason: str = ""
    created: float = 0.0
    sent_at: float | None = None
    finished_at: float | None = None
    job: str | None = None
    final: Sample | None = None

    @property
    def targets(self) -> dict[str, float]:
        """The joint positions the command ends at (trajectories and the hand)."""
        if self.kind == "gripper":
            return dict(zip(HAND_JOINTS, HAND_POSTURES[self.body["close"]]))
        if self.kind in TRAJECTORY_KINDS:
            t = self.body["trajectory"]
            return dict(zip(t["joint_names"], t["points"][-1]["positions"]))
        return {}

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "home": self.home, "robot": self.robot, "kind": self.kind,
                               **self.body, "status": self.status, "reason": self.reason,
                               "duration_s": self.duration_s, "timeout_s": self.timeout_s,
                               "tolerance": self.tolerance, "created": self.created, "sent_at": self.sent_at,
                               "finished_at": self.finished_at, "job": self.job}
        if self.targets:
            out["targets"] = self.targets
        if self.final is not None:
            out["final_state"] = {"time": self.final.time, "joints": {k: self.final.joints.get(k) for k in self.targets},
                                  "base": dict(zip(("x", "y", "yaw"), self.final.base))}
        return out


def _number(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InvalidCommandError(f"{what} must be a finite number, not {v!r}")
    return float(v)


def parse_command(body: Any) -> tuple[str, dict[str, Any], float, dict[str, float], float | None]:
    """Validate a command body: (kind, normalised body, nominal duration s, tolerance, time-out s or None)."""
    if not isinstance(body, Mapping):
        raise InvalidCommandError("a command is a JSON object with a 'kind'")
    kind = body.get("kind")
    if kind not in KINDS:
        raise InvalidCommandError(f"unknown command kind {kind!r}; kinds: {', '.join(KINDS)}")
    allowed = {"kind", "timeout_s", "tolerance"} | ({"trajectory"} if kind in TRAJECTORY_KINDS else
                                                    {"goal"} if kind == "move_base" else {"close"})
    extra = set(body) - allowed
    if extra:
        raise InvalidCommandError(f"unknown field {sorted(extra)[0]!r} for a {kind} command; fields: {', '.join(sorted(allowed))}")
    timeout = _number(body["timeout_s"], "timeout_s") if body.get("timeout_s") is not None else None
    if timeout is not None and not 0 < timeout <= 3600:
        raise InvalidCommandError("timeout_s must be in (0, 3600]")
    norm: dict[str, Any]
    duration: float
    if kind in TRAJECTORY_KINDS:
        t = body.get("trajectory")
        if not isinstance(t, Mapping) or not isinstance(t.get("joint_names"), list) or not isinstance(t.get("points"), list):
            raise InvalidCommandError("trajectory must be {joint_names: [...], points: [{positions, time_from_start}]}")
        names = t["joint_names"]
        if not names or len(set(names)) != len(names) or not all(isinstance(n, str) for n in names):
            raise InvalidCommandError("trajectory.joint_names must be distinct joint names")
        if not 1 <= len(t["points"]) <= MAX_POINTS:
            raise InvalidCommandError(f"a trajectory has 1 to {MAX_POINTS} points")
        points: list[dict[str, Any]] = []
        previous = -1.0
        for i, p in enumerate(t["points"]):
            if not isinstance(p, Mapping) or set(p) - {"positions", "time_from_start"}:
                raise InvalidCommandError(f"trajectory.points[{i}] is {{positions, time_from_start}}")
            q = p.get("positions")
            if not isinstance(q, list) or len(q) != len(names):
                raise InvalidCommandError(f"trajectory.points[{i}].positions needs {len(names)} values")
            ts = _number(p.get("time_from_start"), f"trajectory.points[{i}].time_from_start")
            if ts < 0 or ts <= previous:
                raise InvalidCommandError(f"trajectory.points[{i}].time_from_start must increase from 0")
            previous = ts
            points.append({"positions": [_number(v, f"trajectory.points[{i}].positions") for v in q],
                           "time_from_start": ts})
        norm = {"trajectory": {"joint_names": list(names), "points": points}}
        duration = points[-1]["time_from_start"]
        tol = {"joint": JOINT_TOLERANCE}
    elif kind == "move_base":
        g = body.get("goal")
        if not isinstance(g, Mapping) or set(g) != {"x", "y", "yaw"}:
            raise InvalidCommandError("goal must be {x, y, yaw} in the home (map) frame")
        norm = {"goal": {k: _number(g[k], f"goal.{k}") for k in ("x", "y", "yaw")}}
        duration = 0.0
        tol = {"position_m": BASE_TOLERANCE_M, "yaw_rad": BASE_TOLERANCE_RAD}
    else:
        if not isinstance(body.get("close"), bool):
            raise InvalidCommandError("a gripper command needs 'close': true or false")
        norm = {"close": body["close"]}
        duration = HAND_TIME_S
        tol = {"joint": HAND_TOLERANCE}
    given = body.get("tolerance")
    if given is not None:
        if not isinstance(given, Mapping) or set(given) - set(tol):
            raise InvalidCommandError(f"tolerance for a {kind} command takes {', '.join(sorted(tol))}")
        for k, v in given.items():
            if _number(v, f"tolerance.{k}") <= 0:
                raise InvalidCommandError(f"tolerance.{k} must be positive")
            tol[k] = float(v)
    return str(kind), norm, duration, tol, timeout


class CommandQueue:
    """Every robot's commands in one process; `observe` feeds reported states, `tick` applies time-outs."""

    def __init__(self, *, clock: Callable[[], float] = time.time, stale_s: float = STALE_S) -> None:
        self.clock, self.stale_s = clock, stale_s
        self._commands: dict[str, Command] = {}
        self._ids = itertools.count(1)
        self._cv = threading.Condition()
        self._last_state: dict[tuple[str, str], Sample] = {}
        self._samples: dict[tuple[str, str], deque[Sample]] = {}
        self._listeners: list[Callable[[Command], None]] = []

    def on_change(self, listener: Callable[[Command], None]) -> None:
        """Call listener(command) after each status change (outside the queue's lock)."""
        self._listeners.append(listener)

    def _notify(self, changed: Sequence[Command]) -> None:
        for c in changed:
            for f in self._listeners:
                f(c)

    # --- the twin's side ---------------------------------------------------------------------------
    def submit(self, home: str, robot: str, body: Any, *, job: str | None = None) -> Command:
        """Validate and queue a command; InvalidCommandError changes nothing."""
        kind, norm, duration, tol, timeout = parse_command(body)
        with self._cv:
            cid = f"c{next(self._ids)}"
            if timeout is None:
                timeout = duration + 10.0
                last = self._last_state.get((home, robot))
                if kind == "move_base" and last is not None:
                    g = norm["goal"]
                    timeout += math.hypot(g["x"] - last.base[0], g["y"] - last.base[1]) / BASE_SPEED_M_S
                elif kind == "move_base":
                    timeout += 60.0
            c = Command(cid, home, robot, kind, norm, duration, timeout, tol, created=self.clock(), job=job)
            self._commands[cid] = c
            self._cv.notify_all()
        self._notify([c])
        return c

    def get(self, home: str, robot: str, cid: str) -> Command:
        """A command of this robot, by id."""
        with self._cv:
            c = self._commands.get(cid)
            if c is None or c.home != home or c.robot != robot:
                raise UnknownCommandError(f"no command {cid!r} for robot {robot!r} in home {home!r}")
            return c

    def of_robot(self, home: str, robot: str, status: str | None = None) -> list[Command]:
        """The robot's commands, oldest first, optionally of one status."""
        if status is not None and status not in STATUSES:
            raise InvalidCommandError(f"unknown status {status!r}; statuses: {', '.join(STATUSES)}")
        with self._cv:
            return [c for c in self._commands.values()
                    if c.home == home and c.robot == robot and (status is None or c.status == status)]

    def cancel(self, cid: str, reason: str) -> None:
        """End a command that has not finished (its job was cancelled or failed)."""
        with self._cv:
            c = self._commands[cid]
            changed = self._finish(c, "cancelled", reason) if c.status not in TERMINAL else []
        self._notify(changed)

    def running(self) -> list[Command]:
        """Commands queued or sent, of every robot."""
        with self._cv:
            return [c for c in self._commands.values() if c.status in ("queued", "sent")]

    def last_state(self, home: str, robot: str) -> Sample | None:
        """The robot's latest observed state."""
        with self._cv:
            return self._last_state.get((home, robot))

    def samples(self, home: str, robot: str, since: float, until: float | None = None) -> list[Sample]:
        """Observed states received in [since, until]."""
        with self._cv:
            return [s for s in self._samples.get((home, robot), ())
                    if s.received >= since and (until is None or s.received <= until)]

    # --- the bridge's side -------------------------------------------------------------------------
    def claim(self, home: str, robot: str, wait_s: float = 0.0) -> tuple[list[Command], list[str]]:
        """Queued commands of the robot, now `sent` (waiting up to wait_s for one), and the ids still running."""
        deadline = time.monotonic() + max(0.0, min(wait_s, 5.0))
        with self._cv:
            while True:
                queued = [c for c in self._commands.values() if c.home == home and c.robot == robot and c.status == "queued"]
                if queued or time.monotonic() >= deadline:
                    break
                self._cv.wait(deadline - time.monotonic())
            now = self.clock()
            for c in queued:
                c.status, c.sent_at, c.reason = "sent", now, "published by the bridge"
            active = [c.id for c in self._commands.values() if c.home == home and c.robot == robot and c.status == "sent"]
        self._notify(queued)
        return queued, active

    def report(self, home: str, robot: str, cid: str, status: str, reason: str) -> Command:
        """The bridge's word on a command: only `failed` (done is judged from the state, never reported)."""
        if status != "failed":
            raise InvalidCommandError("the bridge reports only status 'failed'; done is judged from the reported state")
        c = self.get(home, robot, cid)
        with self._cv:
            changed = self._finish(c, "failed", f"robot side: {reason}") if c.status not in TERMINAL else []
        self._notify(changed)
        return c

    # --- judging -----------------------------------------------------------------------------------
    def observe(self, home: str, robot: str, sample: Sample) -> None:
        """A reported state: sent commands whose target it reaches (after their nominal duration) are done."""
        changed: list[Command] = []
        with self._cv:
            self._last_state[(home, robot)] = sample
            self._samples.setdefault((home, robot), deque(maxlen=MAX_SAMPLES)).append(sample)
            for c in self._commands.values():
                if c.home == home and c.robot == robot and c.status == "sent" and self._reached(c, sample):
                    c.final = sample
                    changed += self._finish(c, "done", self._why_done(c, sample))
        self._notify(changed)

    def tick(self) -> None:
        """Time-outs, and failure of sent commands when the robot stopped reporting."""
        now = self.clock()
        changed: list[Command] = []
        with self._cv:
            for c in self._commands.values():
                if c.status != "sent" or c.sent_at is None:
                    continue
                last = self._last_state.get((c.home, c.robot))
                heard = max(last.received if last else c.sent_at, c.sent_at)
                if now - heard > self.stale_s:
                    changed += self._finish(c, "failed", f"no state from robot {c.robot!r} for {now - heard:.1f} s "
                                            "(the bridge or the ROS master stopped?)")
                elif now - c.sent_at > c.timeout_s:
                    changed += self._finish(c, "timed_out", f"not at its target within {c.timeout_s:.1f} s; "
                                            f"{self._gap(c, last) if last else 'no state reported'}")
        self._notify(changed)

    def _finish(self, c: Command, status: str, reason: str) -> list[Command]:
        c.status, c.reason, c.finished_at = status, reason, self.clock()
        self._cv.notify_all()
        return [c]

    def _reached(self, c: Command, s: Sample) -> bool:
        if c.sent_at is None or s.received < c.sent_at + c.duration_s:
            return False
        if c.kind == "move_base":  # at the goal and stopped
            g = c.body["goal"]
            still = self._still(c.home, c.robot, s)
            return (still and math.hypot(s.base[0] - g["x"], s.base[1] - g["y"]) <= c.tolerance["position_m"]
                    and abs(_wrap(s.base[2] - g["yaw"])) <= c.tolerance["yaw_rad"])
        tol = c.tolerance["joint"]
        return all(n in s.joints and abs(s.joints[n] - v) <= tol for n, v in c.targets.items())

    def _still(self, home: str, robot: str, s: Sample) -> bool:
        """Whether the base stayed put over the last STILL_S of reports (odometry may come slower than joints)."""
        recent = self._samples.get((home, robot), ())
        span = 0.0
        for old in reversed(recent):
            if s.time - old.time > STILL_S:
                break
            if math.hypot(s.base[0] - old.base[0], s.base[1] - old.base[1]) >= STILL_M \
                    or abs(_wrap(s.base[2] - old.base[2])) >= STILL_RAD:
                return False
            span = s.time - old.time
        return span >= STILL_S / 2

    def _gap(self, c: Command, s: Sample) -> str:
        if c.kind == "move_base":
            g = c.body["goal"]
            return (f"base {math.hypot(s.base[0] - g['x'], s.base[1] - g['y']):.3f} m and "
                    f"{abs(_wrap(s.base[2] - g['yaw'])):.3f} rad from the goal")
        worst = max(((abs(s.joints.get(n, math.inf) - v), n) for n, v in c.targets.items()), default=(0.0, "-"))
        return f"worst joint {worst[1]} {worst[0]:.3f} from its target"

    def _why_done(self, c: Command, s: Sample) -> str:
        return f"reported state within tolerance: {self._gap(c, s)}"


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))
