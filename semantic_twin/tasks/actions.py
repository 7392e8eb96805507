"""The task vocabulary: actions a planner is asked about, atomic plan steps, checks, and the result."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..errors import TwinError

# Actions a script may ask about, and which optional role arguments each takes.
ACTIONS: dict[str, tuple[str, ...]] = {
    "pick": (),
    "place": ("receptacle",),
    "open": (),
    "close": (),
    "toggle_on": (),
    "toggle_off": (),
    "heat": ("appliance",),
    "cool": ("appliance",),
    "slice": ("tool",),
    "fill": ("source",),
}
ROLES = ("appliance", "receptacle", "tool", "source")

# Atomic steps a plan is made of (what a robot executive would run, in order).
STEP_ACTIONS = ("move_base", "open", "close", "pick", "place", "toggle_on", "toggle_off", "slice", "pour")

CHECK_KINDS = ("functional", "state", "physical", "kinematic")


class FeasibilityError(TwinError):
    """A task request that cannot be evaluated at all (as opposed to an infeasible task)."""


class UnknownActionError(FeasibilityError):
    """An action name outside the task vocabulary, or a role argument the action does not take."""


class PlanConflictError(FeasibilityError):
    """A simulated plan cannot be committed: the live twin changed the objects it touches meanwhile."""


@dataclass(frozen=True)
class TaskRequest:
    """What a script asks: an action on an object, optionally naming the appliance, receptacle, tool or source."""

    action: str
    object: str
    appliance: str | None = None
    receptacle: str | None = None
    tool: str | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        if self.action not in ACTIONS:
            raise UnknownActionError(f"unknown action {self.action!r}; actions: {', '.join(ACTIONS)}")
        if not isinstance(self.object, str) or not self.object:
            raise FeasibilityError(f"action {self.action!r} needs an object id")
        allowed = ACTIONS[self.action]
        for role in ROLES:
            value = getattr(self, role)
            if value is not None and role not in allowed:
                takes = f"takes only {', '.join(allowed)}" if allowed else "takes no role argument"
                raise UnknownActionError(f"action {self.action!r} {takes}, not {role!r}")
        if self.action == "place" and self.receptacle is None:
            raise FeasibilityError("action 'place' needs a receptacle")

    def roles(self) -> dict[str, str]:
        return {r: getattr(self, r) for r in ROLES if getattr(self, r) is not None}


@dataclass(frozen=True)
class Step:
    """One atomic step: its action, the object it acts on (none for move_base) and its arguments."""

    action: str
    object: str | None = None
    args: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"action": self.action}
        if self.object is not None:
            out["object"] = self.object
        out.update(self.args)
        return out

    def __str__(self) -> str:
        if self.action == "move_base":
            return f"move_base(x={self.args['x']:.2f}, y={self.args['y']:.2f}, yaw={self.args['yaw']:.2f})"
        extra = [str(v) for k, v in self.args.items() if k in ("receptacle", "tool", "into")]
        return f"{self.action}({', '.join([self.object or '', *extra])})"


@dataclass(frozen=True)
class Check:
    """One check the planner made: its kind, name, the object it is about, outcome, reason and numbers."""

    kind: str
    name: str
    passed: bool
    reason: str
    subject: str | None = None
    data: dict[str, Any] = field(default_factory=dict)
    blocking: bool = True  # False: informative only (e.g. unreachable from where the robot stands, resolved by a move)

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "subject": self.subject, "passed": self.passed,
                "blocking": self.blocking, "reason": self.reason, "data": self.data}


@dataclass(frozen=True)
class Chosen:
    """An object the planner chose for a role (appliance, receptacle, tool, source) and why."""

    id: str
    reason: str

    def as_dict(self) -> dict[str, str]:
        return {"id": self.id, "reason": self.reason}


@dataclass(frozen=True)
class FeasibilityResult:
    """Whether a task is feasible, what it chose, the ordered plan, and every check with its outcome."""

    home: str
    request: TaskRequest
    feasible: bool
    reason: str
    plan: tuple[Step, ...]
    checks: tuple[Check, ...]
    chosen: dict[str, Chosen]
    robot: str | None = None
    elapsed_ms: float = 0.0
    proposed_base_pose: dict[str, float] | None = None  # when base motion was not allowed: where it would work
    partial_plan: tuple[Step, ...] = ()  # infeasible only: the steps planned before the failing check
    # step index → the checked arm motion (kinematics.grasp.GraspPlan) of that step: what the demo draws
    motions: dict[int, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def failed(self) -> Check | None:
        """The first failing blocking check (None when feasible)."""
        return next((c for c in self.checks if not c.passed and c.blocking), None)

    @property
    def base_pose(self) -> dict[str, float] | None:
        """The first move_base target of the plan, if the robot has to move."""
        step = next((s for s in self.plan if s.action == "move_base"), None)
        return None if step is None else {k: step.args[k] for k in ("x", "y", "yaw")}

    def check(self, name: str) -> Check:
        """The first check of that name (KeyError if none)."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def steps(self, *, include_moves: bool = True) -> list[str]:
        """The plan as action names (optionally without move_base)."""
        return [s.action for s in self.plan if include_moves or s.action != "move_base"]

    def as_dict(self) -> dict[str, Any]:
        failed = self.failed
        return {
            "home": self.home,
            "action": self.request.action,
            "object": self.request.object,
            "feasible": self.feasible,
            "reason": self.reason,
            "failed_check": None if failed is None else failed.name,
            "chosen": {role: c.as_dict() for role, c in self.chosen.items()},
            **{role: c.id for role, c in self.chosen.items()},
            "robot": self.robot,
            "base_pose": self.base_pose,
            "proposed_base_pose": self.proposed_base_pose,
            "plan": [s.as_dict() for s in self.plan],
            "partial_plan": [s.as_dict() for s in self.partial_plan],
            "checks": [c.as_dict() for c in self.checks],
            "elapsed_ms": round(self.elapsed_ms, 2),
        }
