"""Kinematic checks on TIAGo: can the hand reach a grasp (or a handle) from a base pose, collision-free; where to stand.

A thin adapter over `kinematics.grasp` and `kinematics.base_pose`: `Reach.check` is `plan_grasp` (a pick: reach, approach, fingers
closed to contact, lift, carry), `plan_place` (a placement of the held object) or `plan_grasp(touch=True)`
(a handle or button), each from the arm's current configuration with every segment densely checked
against the home and the robot itself; `Reach.search` is `search_base_pose` over candidates ordered by
travel from the current pose. What is task-specific stays with the caller (`plan.py`, `geometry.py`):
which boxes are obstacles (not the robot, the held object, the touched object; a receptacle as its
walls and door), the raised target of a flat object, and handle points that face the base pose.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any


from kinematics.collision import WorldObstacle
from kinematics.base_pose import propose_base_poses, search_base_pose
from kinematics.grasp import GraspPlan, plan_grasp, plan_place
from kinematics.grasp_poses import (BASE_RADIUS_M, GRASP_CANDIDATES, BasePose, GraspObject, Hold, arm_reach,
                                    shoulder_distance)
from kinematics.robot import TiagoModel

APPROACH_M = 0.10
PLACE_APPROACH_M = 0.20
IK_BUDGET_S = 0.01  # per IK of plan_grasp's second pass (its first pass uses the 2 ms quick budget)
MAX_BASE_CANDIDATES = 12

_lock = threading.Lock()


@functools.lru_cache(maxsize=1)
def default_robot() -> TiagoModel:
    """TIAGo (arm chain, torso down), loaded once per process."""
    with _lock:
        return TiagoModel()


@dataclass(frozen=True)
class ReachResult:
    """Outcome of one kinematic check: ok, why, the base pose, and the numbers behind it."""

    ok: bool
    reason: str
    base: BasePose
    data: dict[str, Any] = field(default_factory=dict)
    plan: GraspPlan | None = None  # the checked arm motion


@dataclass(frozen=True)
class Motion:
    """What the arm does: "grasp" (a pick), "place" (the held object, `hold`) or "touch" (a handle, a button),
    starting from q_current (None: kinematics.grasp_poses.READY_CONFIGURATION)."""

    kind: str = "touch"
    q_current: Any = None
    hold: Hold | None = None
    heading: float | None = None  # the hand's direction into a receptacle's opening (world yaw)


def _pose(b: BasePose) -> dict[str, float]:
    return {"x": round(b.x, 4), "y": round(b.y, 4), "yaw": round(b.yaw, 4)}


class Reach:
    """Kinematic checker for one robot model (build one per robot; calls share the model's scratch data)."""

    def __init__(self, robot: TiagoModel | None = None, *, ik_budget_s: float = IK_BUDGET_S,
                 max_base_candidates: int = MAX_BASE_CANDIDATES) -> None:
        self._robot = robot
        self.ik_budget_s = ik_budget_s
        self.max_base_candidates = max_base_candidates

    @property
    def robot(self) -> TiagoModel:
        if self._robot is None:
            self._robot = default_robot()
        return self._robot

    @property
    def reach_m(self) -> float:
        """Bound on the shoulder → grasp-frame distance (m) over every in-limit configuration (`arm_reach`)."""
        return arm_reach(self.robot)[1]

    def warm_up(self) -> None:
        """Build the robot's cached collision data and reach bound now rather than on the first check."""
        from kinematics.robot_geometry import robot_geometry

        robot_geometry(self.robot)
        arm_reach(self.robot)

    def planner(self, motion: Motion) -> Callable[..., GraspPlan]:
        """plan(robot, target, base, obstacles=..., **options) for a motion (the callable search_base_pose takes)."""
        common = {"approach_distance": APPROACH_M, "time_budget_s": self.ik_budget_s, "q_current": motion.q_current}
        if motion.kind == "place":
            if motion.hold is None:
                raise ValueError("a place motion needs the hold of the object in the hand")
            # the held object and the closed fingers start a hand's length out of a receptacle's opening
            place = {**common, "approach_distance": PLACE_APPROACH_M}
            return lambda robot, target, base, **kw: plan_place(robot, motion.hold, target, base, heading=motion.heading,
                                                                **place, **kw)
        touch = motion.kind == "touch"
        return lambda robot, target, base, **kw: plan_grasp(robot, target, base, touch=touch, heading=motion.heading,
                                                            **common, **kw)

    def _result(self, plan: GraspPlan, target: GraspObject, obstacles: int) -> ReachResult:
        base = plan.base_pose
        d = plan.shoulder_distance_m if plan.shoulder_distance_m is not None else \
            shoulder_distance(self.robot, target, base)
        data: dict[str, Any] = {"base_pose": _pose(base), "shoulder_distance_m": round(d, 3),
                                "arm_reach_m": round(self.reach_m, 3), "obstacles": obstacles}
        if not plan.ok:
            return ReachResult(False, plan.reason, base, data, plan)
        k = plan.candidate if plan.candidate is not None else 0
        az, flip = GRASP_CANDIDATES[k]
        report = plan.collision
        near = plan.obstacles_in_reach
        data.update(candidate=k, azimuth_offset=az, flip=flip, ik_error_mm=round(plan.grasp_ik.pos_error_m * 1000, 2),
                    q_grasp=[round(float(v), 4) for v in plan.grasp_ik.q],
                    checked_configurations=report.checked_configurations if report else 0,
                    pair_checks=report.pair_checks if report else 0, obstacles_in_reach=list(near))
        data.update(segments=[s.name for s in plan.segments])
        if plan.closing is not None:
            data.update(finger_contacts=list(plan.closing.contacts),
                        finger_closure=[round(c, 3) for c in plan.closing.posture.closure])
        boxes = (f"{len(near)} of {obstacles} boxes within the robot's reach ({', '.join(near)})" if near
                 else f"none of {obstacles} boxes within the robot's reach")
        fingers = (f"; fingers closed to contact ({', '.join(plan.closing.contacts)})" if plan.closing is not None
                   else "")
        reason = (f"reachable (grasp candidate {k}, IK error {plan.grasp_ik.pos_error_m * 1000:.1f} mm); "
                  f"{' → '.join(data['segments'])} collision-free (self and world) over "
                  f"{data['checked_configurations']} configurations{fingers}; {boxes}")
        return ReachResult(True, reason, base, data, plan)

    # --- one base pose ---------------------------------------------------------------------------
    def check(self, target: GraspObject, base: BasePose, obstacles: Sequence[WorldObstacle],
              motion: Motion = Motion()) -> ReachResult:
        """Can the arm do `motion` on `target` (side grasp, 10 cm approach) from `base`, collision-free among `obstacles`?"""
        plan = self.planner(motion)(self.robot, target, base, obstacles=obstacles)
        return self._result(plan, target, len(obstacles))

    # --- base-pose search ----------------------------------------------------------------------
    def candidates(self, around: GraspObject, furniture: Sequence[WorldObstacle], current: BasePose,
                   allowed: Callable[[float, float], bool], heading: float | None = None) -> list[BasePose]:
        """Base poses on rings around the object, footprint clear of furniture and inside the rooms, nearest first;
        with heading (a receptacle's opening), those in front of the opening first."""
        poses = [p for p in propose_base_poses(around, furniture) if allowed(p.x, p.y)]

        def cost(p: BasePose) -> tuple[float, float]:
            turn = abs(math.atan2(math.sin(p.yaw - current.yaw), math.cos(p.yaw - current.yaw)))
            travel = math.hypot(p.x - current.x, p.y - current.y) + 0.1 * turn
            if heading is None:
                return 0.0, travel
            look = math.atan2(around.y - p.y, around.x - p.x) - heading
            return round(abs(math.atan2(math.sin(look), math.cos(look))), 1), travel  # 0.1 rad bins, then travel
        return sorted(poses, key=cost)

    def search(self, target_at: Callable[[BasePose], GraspObject], around: GraspObject,
               furniture: Sequence[WorldObstacle], current: BasePose,
               obstacles_at: Callable[[BasePose], Sequence[WorldObstacle]],
               allowed: Callable[[float, float], bool], motion: Motion = Motion()
               ) -> tuple[ReachResult | None, dict[str, Any]]:
        """A near candidate base pose from which the target is reachable, with search statistics.

        The nearest (by travel) is planned first; if it fails, the next max_base_candidates are ranked by
        one vectorised IK pass (search_base_pose) and planned in that order.
        """
        poses = self.candidates(around, furniture, current, allowed, motion.heading)
        found = search_base_pose(self.robot, target_at, furniture, candidates=poses, obstacles=obstacles_at,
                                 max_plans=self.max_base_candidates, rank_pool=self.max_base_candidates,
                                 plan=self.planner(motion), heading=motion.heading)
        stats: dict[str, Any] = {"candidates": found.candidates, "within_reach": found.within_reach,
                                 "tried": found.tried}
        if found.plan is None:
            if found.last is not None:
                stats["last_reason"] = found.last.reason
            return None, stats
        plan = found.plan
        return self._result(plan, target_at(plan.base_pose), len(obstacles_at(plan.base_pose))), stats


__all__ = ["BASE_RADIUS_M", "Motion", "Reach", "ReachResult", "default_robot"]
