"""Where the base can stand for a grasp: candidate poses on rings around the target, and the search over them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from kinematics.collision import WorldObstacle
from kinematics.errors import InvalidArgumentError
from kinematics.grasp import IK_RETRIES, GraspPlan, plan_grasp
from kinematics.grasp_poses import (BASE_RADIUS_M, GRASP_FRAME, BasePose, GraspObject, arm_reach, shoulder_distance,
                                    side_grasp_poses)
from kinematics.ik import solve_ik_batch
from kinematics.robot import TiagoModel, as_se3


def _circle_clear_of_box(cx: float, cy: float, radius: float, box: WorldObstacle) -> bool:
    """True if a floor disc misses a box's footprint (the box's yaw only; boxes resting upright)."""
    M = as_se3(box.world_T_object)
    local = M.rotation.T @ (np.array([cx, cy, M.translation[2]]) - M.translation)
    half = 0.5 * np.asarray(box.size_xyz[:2])
    nearest = np.clip(local[:2], -half, half)
    return float(np.linalg.norm(local[:2] - nearest)) > radius


def propose_base_poses(
    obj: GraspObject,
    furniture: Sequence[WorldObstacle] = (),
    *,
    radii: Sequence[float] = (0.55, 0.65, 0.75, 0.85),
    n_angles: int = 16,
    yaw_offsets: Sequence[float] = (0.0, 0.35, -0.35),
    clearance_m: float = 0.05,
) -> list[BasePose]:
    """Candidate base poses on rings around obj, facing it, whose footprint disc clears every furniture box.

    Ordered by ring (nearest first), then by angle; yaw faces the object plus each of yaw_offsets
    (the arm is mounted right of centre, so a slight turn often helps).
    """
    candidates = []
    for radius in radii:
        for k in range(n_angles):
            angle = 2.0 * math.pi * k / n_angles
            bx, by = obj.x + radius * math.cos(angle), obj.y + radius * math.sin(angle)
            if not all(_circle_clear_of_box(bx, by, BASE_RADIUS_M + clearance_m, f) for f in furniture):
                continue
            facing = math.atan2(obj.y - by, obj.x - bx)
            for off in yaw_offsets:
                candidates.append(BasePose(bx, by, math.atan2(math.sin(facing + off), math.cos(facing + off))))
    return candidates


@dataclass(frozen=True)
class BasePoseSearch:
    """Outcome of search_base_pose: the first plan that worked (or None) and what the search did."""

    plan: GraspPlan | None
    candidates: int  # base poses proposed (or given)
    within_reach: int  # of those, with the target inside the arm's reach bound
    tried: int  # full plan_grasp calls made
    last: GraspPlan | None = None  # the last failed plan, if any

    @property
    def ok(self) -> bool:
        """True if a base pose works."""
        return self.plan is not None


def search_base_pose(
    robot: TiagoModel,
    obj: GraspObject | Callable[[BasePose], GraspObject],
    furniture: Sequence[WorldObstacle] = (),
    *,
    candidates: Sequence[BasePose] | None = None,
    max_plans: int = 20,
    obstacles: Sequence[WorldObstacle] | Callable[[BasePose], Sequence[WorldObstacle]] | None = None,
    rank: bool = True,
    rank_pool: int | None = None,
    around: GraspObject | None = None,
    plan: Callable[..., GraspPlan] | None = None,
    heading: float | None = None,
    **plan_kwargs,
) -> BasePoseSearch:
    """The first base pose (from propose_base_poses unless given) from which plan_grasp succeeds, with statistics.

    obj may depend on where the robot stands (a callable BasePose → GraspObject, e.g. the face of a
    door handle that looks at the base). obstacles are what the arm must miss (default: furniture; a
    callable BasePose → obstacles for a per-pose selection); furniture only places the footprint (and
    the rings, around obj). around: what the rings are centred on (default obj; needed for a callable
    obj without candidates). plan: the planner called per base pose, plan(robot, target, base,
    obstacles=..., ik_retries=..., **plan_kwargs) (default plan_grasp; e.g. a plan_place for a placement);
    heading: the hand's direction of the nominal grasp the ranking screen solves (side_grasp_poses).

    Cheapest first, early exit: candidates whose target is beyond the arm's reach bound are skipped
    without planning; the first in order is planned with the quick IK pass only (plan_grasp
    ik_retries=0); if it fails and rank is set, one vectorised LM pass (no restarts) over the rest's
    nominal grasp puts those that converge first (order otherwise kept; only the next rank_pool
    candidates in order if given, the others after them), and they are planned the same way. Only if none works, those that failed on IK alone are planned again with plan_grasp's IK
    retries. At most max_plans candidates are planned.
    """
    target_at = obj if callable(obj) else (lambda _b, o=obj: o)
    if candidates is None:
        centre = around if around is not None else (None if callable(obj) else obj)
        if centre is None:
            raise InvalidArgumentError("search_base_pose: a callable obj needs candidates or around")
        poses = propose_base_poses(centre, furniture)
    else:
        poses = list(candidates)
    _, reach = arm_reach(robot)
    targets = {i: target_at(p) for i, p in enumerate(poses)}
    within = [i for i in range(len(poses)) if shoulder_distance(robot, targets[i], poses[i]) <= reach]
    tried, last = 0, None
    retries = plan_kwargs.pop("ik_retries", IK_RETRIES)
    planner = plan_grasp if plan is None else plan

    def plan_at(i: int, n_retries: int) -> GraspPlan:
        nonlocal tried, last
        obs = furniture if obstacles is None else (obstacles(poses[i]) if callable(obstacles) else obstacles)
        result = planner(robot, targets[i], poses[i], obstacles=obs, ik_retries=n_retries, **plan_kwargs)
        tried += 1
        if not result.ok:
            last = result
        return result

    order = within[:1]
    ik_misses: list[int] = []
    k = 0
    while k < min(len(within), max_plans):
        if k == 1 and rank:  # the first choice failed: rank the rest before planning them
            rest = within[1:] if rank_pool is None else within[1:1 + rank_pool]
            nominal = [poses[i].world_T_base().actInv(side_grasp_poses(targets[i], poses[i], heading=heading)[1])
                       for i in rest]
            screen = solve_ik_batch(robot, nominal, seed=plan_kwargs.get("q_current"), frame=GRASP_FRAME,
                                    restart_misses=False)
            order += [i for _, i in sorted(zip((not r.success for r in screen), rest))] + within[1 + len(rest):]
        elif k >= len(order):
            order = within
        i = order[k]
        found = plan_at(i, 0)
        if found.ok:
            return BasePoseSearch(found, len(poses), len(within), tried, last)
        if found.reason.startswith("unreachable: ") and found.candidate is not None:
            ik_misses.append(i)
        k += 1
    if retries > 0:
        for i in ik_misses:
            found = plan_at(i, retries)
            if found.ok:
                return BasePoseSearch(found, len(poses), len(within), tried, last)
    return BasePoseSearch(None, len(poses), len(within), tried, last)


def find_base_pose(
    robot: TiagoModel,
    obj: GraspObject | Callable[[BasePose], GraspObject],
    furniture: Sequence[WorldObstacle] = (),
    *,
    candidates: Sequence[BasePose] | None = None,
    max_plans: int = 20,
    **kwargs,
) -> GraspPlan | None:
    """First base pose from which plan_grasp succeeds, as its GraspPlan (None if none works): search_base_pose's plan.

    kwargs: search_base_pose's obstacles / rank, and plan_grasp's options (furniture is the arm's
    obstacles unless obstacles is given).
    """
    return search_base_pose(robot, obj, furniture, candidates=candidates, max_plans=max_plans, **kwargs).plan
