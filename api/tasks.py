"""REST endpoints for task feasibility and plan simulation (`POST /tasks/feasibility`, `POST /tasks/simulate`).

Included by `api.app.create_app`; the handlers are plain `def`s (FastAPI's thread pool), and planning
runs under one lock because the kinematics model's scratch data is shared.
"""

from __future__ import annotations

import functools
import threading
from typing import TYPE_CHECKING, Any, Optional

from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from semantic_twin.objects import ID_PATTERN
from semantic_twin.tasks import ACTIONS, PlanConflictError, TaskRequest
from semantic_twin.world import World

from .auth import Auth
from .errors import error_response, error_responses
from .limits import json_body
from .objects import json_response

if TYPE_CHECKING:
    from semantic_twin.tasks import Planner



class TaskIn(BaseModel):
    """A task: an action on an object, optionally naming the appliance, receptacle, tool or liquid source."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"action": "heat", "object": "cup", "appliance": "microwave"}]})

    action: str = Field(max_length=64, description=f"one of {', '.join(ACTIONS)}")
    object: str = Field(pattern=ID_PATTERN, description="id of the object the action is on")
    appliance: Optional[str] = Field(None, pattern=ID_PATTERN, description="heat/cool: the appliance to use")
    receptacle: Optional[str] = Field(None, pattern=ID_PATTERN, description="place: where to put the object")
    tool: Optional[str] = Field(None, pattern=ID_PATTERN, description="slice: the cutting tool")
    source: Optional[str] = Field(None, pattern=ID_PATTERN, description="fill: the liquid source (faucet or filled vessel)")
    home: Optional[str] = Field(None, pattern=ID_PATTERN, description="home id (default: the server's default home)")
    allow_base_motion: bool = Field(True, description="false: only the robot's current base pose; a working "
                                                      "one is then proposed as proposed_base_pose")

    def request(self) -> TaskRequest:
        return TaskRequest(self.action, self.object, appliance=self.appliance, receptacle=self.receptacle,
                           tool=self.tool, source=self.source)


class SimulateIn(TaskIn):
    """A task to simulate on a copy of the home, and whether to write the result to the twin."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"action": "heat", "object": "cup", "commit": False}]})
    commit: bool = Field(False, description="write the simulated result to the live twin (needs the write token)")


class FeasibilityCheckOut(BaseModel):
    """One check the planner made, and its outcome."""

    name: str = Field(description="what was checked, e.g. reach(cup) or fits_inside(cup, microwave)")
    kind: str = Field(description="functional, state, physical or kinematic")
    subject: Optional[str] = Field(description="id of the object checked, null if none")
    passed: bool = Field(description="true if the check passed")
    blocking: bool = Field(description="false: informative only (e.g. out of reach from where the robot stands, "
                                       "which a base move resolves)")
    reason: str = Field(description="why it passed or failed, with the numbers compared")
    data: dict[str, Any] = Field(description="the check's figures (distances in m, angles and joint positions in rad)")


class ChosenOut(BaseModel):
    """An object the planner chose for a role, and why."""

    id: str = Field(description="id of the chosen object")
    reason: str = Field(description="why this one was chosen")


_BASE_POSE = "{x, y, yaw}: m in the home frame, and rad"


class FeasibilityOut(BaseModel):
    """Whether the robot can do the task now, what the planner chose, the plan and every check."""

    model_config = ConfigDict(extra="allow", json_schema_extra={
        "additionalProperties": {"description": "each chosen role's id (appliance, receptacle, tool, source)"}})

    home: str = Field(description="id of the home planned in")
    action: str = Field(description="the task's action")
    object: str = Field(description="id of the object the action is on")
    feasible: bool = Field(description="true if every blocking check passed")
    reason: str = Field(description="why it is feasible, or the failing check's reason")
    failed_check: Optional[str] = Field(description="name of the first failing blocking check, null if feasible")
    chosen: dict[str, ChosenOut] = Field(description="role (appliance, receptacle, tool, source) → the object chosen")
    robot: Optional[str] = Field(description="id of the robot planned for, null if the home has none")
    base_pose: Optional[dict[str, float]] = Field(description="where the robot's base stands for the task, "
                                                              + _BASE_POSE)
    proposed_base_pose: Optional[dict[str, float]] = Field(
        description="with allow_base_motion false: a base pose from which the task would work, " + _BASE_POSE)
    plan: list[dict[str, Any]] = Field(description="ordered atomic steps, each with `action` (move_base, open, "
                                                   "close, pick, place, toggle_on, toggle_off, slice, pour)")
    checks: list[FeasibilityCheckOut] = Field(description="every check made, in order")
    elapsed_ms: float = Field(description="planning time, ms")


class SimulationOut(FeasibilityOut):
    """The feasibility answer, plus what the plan would change."""

    applied: bool = Field(description="true if the plan was feasible and its effects were applied to the copy")
    committed: bool = Field(description="true if the effects were written to the live twin")
    changes: dict[str, Any] = Field(description="per changed object: state, pose, relations as [before, after]")
    objects: dict[str, Any] = Field(description="changed objects as they would be after the plan")


def tasks_router(world: World, auth: Auth, *, default_home: str = "paper_lab",
                 planner: Planner | None = None) -> APIRouter:
    """The /tasks endpoints over `world`, checked by `auth` against the body's home.

    Both endpoints are reads (planning and simulating change nothing); a simulate with
    `"commit": true` writes, so it also needs the write right.
    """
    router = APIRouter(tags=["tasks"], dependencies=[Depends(json_body)])
    lock = threading.Lock()

    @functools.cache
    def the_planner() -> Planner:
        """`planner`, else one over `world`; made on the first plan, as it loads the kinematics (not at start-up)."""
        from semantic_twin.tasks import Planner

        return planner or Planner(world)
    errors = error_responses(400, 401, 403, 404, 405, 408, 409, 413, 415, 421, 422, 429, 503)

    @router.post("/tasks/feasibility", response_model=FeasibilityOut, responses=errors,
                 response_description="the verdict, the plan and every check")  # type: ignore[arg-type]
    def feasibility(body: TaskIn, request: Request) -> Response:
        """Whether the robot can do the task now: `feasible`, the chosen objects, the `plan` and every check."""
        auth.require(request, "read", body.home or default_home)
        req = body.request()
        with lock:
            result = the_planner().evaluate(body.home or default_home, req, allow_base_motion=body.allow_base_motion)
        return json_response(result.as_dict())

    @router.post("/tasks/simulate", response_model=SimulationOut, responses=errors,
                 response_description="the verdict and the changes the plan makes")  # type: ignore[arg-type]
    def simulate_task(body: SimulateIn, request: Request) -> Response:
        """Plan the task and apply its effects to a copy of the home; with `commit`, write them to the twin."""
        home = body.home or default_home
        auth.require(request, "write" if body.commit else "read", home)
        req = body.request()
        with lock:
            from semantic_twin.tasks import simulate

            sim = simulate(world, home, req, planner=the_planner(), allow_base_motion=body.allow_base_motion)
            if body.commit and sim.applied:
                try:
                    sim.commit()
                except PlanConflictError as exc:
                    return error_response(409, "PlanConflictError", str(exc))
        return json_response(sim.as_dict())

    return router


__all__ = ["tasks_router", "TaskIn", "SimulateIn"]
