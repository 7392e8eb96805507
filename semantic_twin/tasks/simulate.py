"""Simulate a plan on a copy of the home: apply its steps' effects in one transaction on `world.fork(home)`.

The live twin is not touched until `Simulation.commit()`, which writes the same objects to it with one
`World.apply_changes` call (one transaction, relations and thermal links re-derived), provided the
objects the plan touches have not changed in the live twin meanwhile.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..objects import TwinObject
from ..world import World
from .actions import FeasibilityResult, PlanConflictError, TaskRequest
from .effects import apply_step
from .plan import Planner


def _core(o: TwinObject | None) -> tuple[Any, ...] | None:
    return None if o is None else (o.cls, o.pose, o.size, o.state, o.mass_kg, o.material)


@dataclass
class Simulation:
    """The home after a plan: `world` is the forked copy with the effects applied; the source is untouched."""

    source: World
    home: str
    result: FeasibilityResult
    world: World
    before: dict[str, TwinObject]  # live objects the plan changes, as they were
    written: dict[str, TwinObject]  # objects the steps set (what commit writes)
    derived: dict[str, TwinObject | None] = field(default_factory=dict)  # everything the fork re-derived
    committed: bool = False

    @property
    def applied(self) -> bool:
        """Whether the plan was feasible and its effects applied to the copy."""
        return self.result.feasible

    def get(self, oid: str) -> TwinObject:
        """An object as it would be after the plan."""
        return self.world.get(self.home, oid)

    def diff(self) -> dict[str, dict[str, Any]]:
        """Per changed object: state, pose and relation changes (before → after)."""
        out: dict[str, dict[str, Any]] = {}
        for oid in sorted(self.derived):
            after = self.world.get(self.home, oid)
            before = self.before.get(oid) or self.source.get(self.home, oid)
            d: dict[str, Any] = {}
            states = {k: [before.state.get(k), after.state.get(k)]
                      for k in sorted(set(before.state) | set(after.state)) if before.state.get(k) != after.state.get(k)}
            if states:
                d["state"] = states
            if before.pose != after.pose:
                d["pose"] = [_pose(before), _pose(after)]
            rb, ra = before.relations.as_dict(), after.relations.as_dict()
            rel = {k: [rb[k], ra[k]] for k in rb if rb[k] != ra[k]}
            if rel:
                d["relations"] = rel
            if d:
                out[oid] = d
        return out

    def commit(self) -> dict[str, TwinObject | None]:
        """Write the simulated objects to the live twin in one transaction; return what changed there."""
        if not self.applied:
            raise PlanConflictError(f"nothing to commit: the plan is infeasible ({self.result.reason})")
        if self.committed:
            raise PlanConflictError("this simulation was already committed")
        for oid, old in self.before.items():
            now = self.source.get(self.home, oid)
            if _core(now) != _core(old):
                raise PlanConflictError(f"{oid} changed in the live twin since the simulation; simulate again")
        changes = self.source.apply_changes(self.home, self.written, source="task")
        self.committed = True
        return changes

    def as_dict(self) -> dict[str, Any]:
        out = self.result.as_dict()
        out.update(applied=self.applied, committed=self.committed, changes=self.diff(),
                   objects={oid: self.world.get(self.home, oid).as_dict() for oid in sorted(self.derived)
                            if self.derived[oid] is not None})
        return out


def _pose(o: TwinObject) -> dict[str, float]:
    return {"x": o.pose.x, "y": o.pose.y, "z": o.pose.z, "yaw": o.pose.yaw}


def simulate(world: World, home: str, task: FeasibilityResult | TaskRequest, *,
             planner: Planner | None = None, allow_base_motion: bool = True) -> Simulation:
    """Plan `task` (or take a FeasibilityResult's plan) and apply its effects to a fork of the home."""
    if isinstance(task, TaskRequest):
        task = (planner or Planner(world)).evaluate(home, task, allow_base_motion=allow_base_motion)
    copy = world.fork(home)
    if not task.feasible:
        return Simulation(world, home, task, copy, {}, {})
    objects = {o.id: o for o in copy.objects(home)}
    start = dict(objects)
    touched: set[str] = set()
    onto = world.ontology
    for step in task.plan:
        touched |= apply_step(onto, objects, step, task.robot)
    written = {oid: objects[oid] for oid in sorted(touched)}
    derived = copy.apply_changes(home, written) if written else {}
    return Simulation(world, home, task, copy, {oid: start[oid] for oid in written}, written, derived)
