"""Task feasibility for the twin's robot: checks with reasons, ordered plans of atomic steps, simulation.

    from semantic_twin.tasks import Planner, simulate
    planner = Planner(world)
    r = planner.feasibility("paper_lab", "heat", "cup")
    r.feasible, r.reason, [s.as_dict() for s in r.plan], r.checks
    sim = simulate(world, "paper_lab", r)        # effects applied to world.fork(home); live twin untouched
    sim.world.get("paper_lab", "cup").state      # {'temperature': 'Hot', ...}
    sim.commit()                                 # one apply_changes transaction on the live twin

The planner, the reach checks and the simulation are imported on first use: they load the kinematics
(Pinocchio, the numba IK), which a process that never plans (a server's start) need not wait for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .actions import (ACTIONS, STEP_ACTIONS, Check, Chosen, FeasibilityError, FeasibilityResult, PlanConflictError,
                      Step, TaskRequest, UnknownActionError)

if TYPE_CHECKING:
    from .plan import PAYLOAD_KG, Planner
    from .reach import Reach, default_robot
    from .simulate import Simulation, simulate

_LATE = {"PAYLOAD_KG": "plan", "Planner": "plan", "Reach": "reach", "default_robot": "reach",
         "Simulation": "simulate", "simulate": "simulate"}

__all__ = ["ACTIONS", "STEP_ACTIONS", "Check", "Chosen", "FeasibilityError", "FeasibilityResult", "PAYLOAD_KG",
           "PlanConflictError", "Planner", "Reach", "Simulation", "Step", "TaskRequest", "UnknownActionError",
           "default_robot", "simulate"]


def __getattr__(name: str) -> Any:
    module = _LATE.get(name)
    if module is None:
        raise AttributeError(f"module 'semantic_twin.tasks' has no attribute {name!r}")
    loaded = importlib.import_module(f".{module}", __name__)
    # Bound here, so that the function `simulate` wins over the submodule of that name the import just set.
    for late, home in _LATE.items():
        if home == module:
            globals()[late] = getattr(loaded, late)
    return globals()[name]
