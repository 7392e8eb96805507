"""The whole Hey5 grasp and placement, each motion a collision-checked quintic (`phases`).

A grasp (`plan_grasp`) runs from the arm's current configuration: reach (start → pre-grasp, hand open
in its pre-shape), approach (pre-grasp → grasp, fingers sliding past the object), the fingers closed
to contact (`hand.close_to_contact`, coal distance), lift, carry. Until the fingers close the object is
an obstacle like the furniture; from then on it is part of the robot (a body attached to the grasp
frame, checked against the home and the robot's other links). A placement (`plan_place`) is the same
in reverse: reach the pre-place pose with the object held, insert, lower, open the hand, retreat;
the receptacle's walls and door are obstacles throughout. Every segment is checked densely (no point
of a geometry that could touch something moves more than max_sweep_m between two checks).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import coal
import numpy as np
import pinocchio as pin

from kinematics.collision import DEFAULT_MAX_SWEEP_M, CollisionScene, WorldObstacle
from kinematics.collision_report import CollisionReport
from kinematics.grasp_poses import (GRASP_CANDIDATES, READY_CONFIGURATION, BasePose, GraspObject, Hold, arm_reach,
                                    holding, shoulder_distance, side_grasp_poses)
from kinematics.hand import MOTORS, OPEN, Closing, close_to_contact, posed
from kinematics.ik import IKResult
from kinematics.robot import TiagoModel
from kinematics.phases import (LIFT_M, Segment, SegmentPlanner, carry_segment, failed_segment, line_segments,
                               reach_segments, shifted, total_report)
from kinematics.trajectory import Trajectory

# A placement inserts the object this high above its spot (a microwave's cavity leaves the hand 8 mm),
# then lowers it.
PLACE_HOVER_M = 0.005
# A grasp holds when the fingers of this many of the 3 motors touch the object (force closure is not analysed).
MIN_TOUCHING_MOTORS = 2
QUICK_IK_BUDGET_S = 0.002  # first pass: LM from the seed converges in well under 1 ms when the pose is reachable
IK_RETRIES = 3  # second pass: the full budget for this many of the closest IK misses


@dataclass(frozen=True)
class GraspPlan:
    """Outcome of plan_grasp (a grasp or a touch) / plan_place: ok, why not, the poses, their IK, the checked segments.

    segments: every motion in order (reach [via], approach, lift, carry for a grasp; reach, insert,
    lower, retreat for a placement); trajectory / collision: the approach → grasp segment and the
    report over all segments (their configuration and pair-test counts summed); closing: the fingers'
    contact; hold: what the hand holds at the end (None after a placement); q_end: the arm at the end.
    candidate: index into GRASP_CANDIDATES of the plan (the one that worked, or the failure reported);
    obstacles_in_reach: names of the obstacles some robot geometry could reach from the base pose.
    """

    ok: bool
    reason: str
    base_pose: BasePose
    world_T_approach: pin.SE3 | None = None
    world_T_grasp: pin.SE3 | None = None
    approach_ik: IKResult | None = None
    grasp_ik: IKResult | None = None
    trajectory: Trajectory | None = None
    collision: CollisionReport | None = None
    candidate: int | None = None
    shoulder_distance_m: float | None = None
    arm_reach_m: float | None = None
    obstacles_in_reach: tuple[str, ...] = ()
    segments: tuple[Segment, ...] = ()
    closing: Closing | None = None
    hold: Hold | None = None
    q_start: np.ndarray | None = None
    q_end: np.ndarray | None = None
    kind: str = "grasp"


def _ik_reason(what: str, obj: GraspObject, distance: float, ik: IKResult) -> str:
    return (f"unreachable: {what} pose of {obj.name} {distance:.2f} m from the shoulder, best IK error "
            f"{ik.pos_error_m * 1000:.0f} mm / {ik.rot_error_rad:.2f} rad")


def _start_check(scene: CollisionScene, q: np.ndarray, base: BasePose, info: dict, kind: str) -> GraspPlan | None:
    report = scene.check(q)
    if not report.in_collision:
        return None
    what = "self-collision" if report.self_collision else "collision"
    return GraspPlan(False, f"start configuration in {what}: {report.describe()}", base, collision=report,
                     q_start=q, kind=kind, **info)


def _candidates(attempt: Callable[[int, float], tuple[GraspPlan, float | None]], obj: GraspObject,
                base_pose: BasePose, info: dict, quick_budget_s: float, time_budget_s: float, ik_retries: int,
                indices: Sequence[int] = tuple(range(len(GRASP_CANDIDATES)))) -> GraspPlan:
    """Try the grasp candidates (indices) with the quick IK budget, then the closest IK misses with the full budget."""
    collision_failure: GraspPlan | None = None
    misses: list[tuple[float, int, GraspPlan]] = []
    for k in indices:
        plan, error = attempt(k, min(quick_budget_s, time_budget_s))
        if plan.ok:
            return plan
        if error is None:
            collision_failure = collision_failure or plan
        else:
            misses.append((error, k, plan))
    misses.sort(key=lambda m: m[:2])
    best_miss = misses[0][2] if misses else None
    if time_budget_s > quick_budget_s:
        for error, k, first in misses[:ik_retries]:
            plan, err = attempt(k, time_budget_s)
            if plan.ok:
                return plan
            if err is None:
                collision_failure = collision_failure or plan
            elif err < error and best_miss is first:
                best_miss = plan
    return collision_failure or best_miss or GraspPlan(False, f"unreachable: no grasp candidate for {obj.name}",
                                                       base_pose, **info)


def plan_grasp(
    robot: TiagoModel,
    obj: GraspObject,
    base_pose: BasePose,
    *,
    obstacles: Sequence[WorldObstacle] = (),
    q_current: np.ndarray | None = None,
    approach_distance: float = 0.10,
    rate_hz: float = 50.0,
    velocity_scale: float = 0.5,
    time_budget_s: float = 0.05,
    quick_budget_s: float = QUICK_IK_BUDGET_S,
    ik_retries: int = IK_RETRIES,
    max_sweep_m: float = DEFAULT_MAX_SWEEP_M,
    touch: bool = False,
    heading: float | None = None,
) -> GraspPlan:
    """The whole grasp of obj from base_pose: reach, approach, close the fingers to contact, lift, carry.

    obstacles: the home's boxes (e.g. the table the object stands on); the object itself is added as
    an obstacle for every configuration before contact, and after the fingers close it is held (part
    of the robot). q_current: the arm's configuration now (default READY_CONFIGURATION); it is checked
    first and a start in collision fails with the links named. Candidate grasps (GRASP_CANDIDATES)
    turn the approach about the vertical (0, ±0.4, ±0.8 rad) and flip the hand; each is tried in turn
    (IK with quick_budget_s, then every segment checked), the ik_retries closest IK misses again with
    time_budget_s. The fingers must close onto the object with the fingers of MIN_TOUCHING_MOTORS motors
    in contact (coal distance ≤ hand.CONTACT_M); a closed hand touching anything else fails.

    heading: the fingers' direction (world yaw) the candidates turn about, e.g. into an open container
    (`opening_heading`); default base → object.

    touch=True plans a reach for a handle or button instead: reach and approach, the target is not an
    obstacle, no closing; the arm then returns to READY_CONFIGURATION (or stays at the approach pose if
    that return collides).

    On failure `ok` is False and `reason` says why, e.g. "unreachable: cup is 1.31 m from the shoulder,
    beyond the arm's 0.96 m reach", "start configuration in collision: arm_4_link with table2",
    "collision at sample 12 of the approach: arm_4_link with table1" or "the fingers close without
    touching cup". A collision is reported in preference to an IK miss (the pose was reachable).
    """
    _, reach = arm_reach(robot)
    distance = shoulder_distance(robot, obj, base_pose)
    info = {"shoulder_distance_m": distance, "arm_reach_m": reach}
    kind = "touch" if touch else "grasp"
    if distance > reach:
        return GraspPlan(False, f"unreachable: {obj.name} is {distance:.2f} m from the shoulder, beyond the arm's "
                                f"{reach:.2f} m reach", base_pose, kind=kind, **info)
    q0 = np.array(READY_CONFIGURATION) if q_current is None else robot.check_configuration(q_current)
    pl = SegmentPlanner(robot, base_pose, obstacles, rate_hz=rate_hz, velocity_scale=velocity_scale,
                        max_sweep_m=max_sweep_m)
    open_hand = posed(robot, OPEN)
    before = pl.scene(open_hand, () if touch else (obj.as_obstacle(),))
    failed = _start_check(before, q0, base_pose, info, kind)
    if failed is not None:
        return failed
    up = np.array([0.0, 0.0, 1.0])

    def attempt(k: int, budget: float) -> tuple[GraspPlan, float | None]:
        """Candidate k: (plan, IK error if an IK failed else None)."""
        az, flip = GRASP_CANDIDATES[k]
        w_a, w_g = side_grasp_poses(obj, base_pose, approach_distance=approach_distance, azimuth_offset=az, flip=flip,
                                    heading=heading)
        common = dict(base_pose=base_pose, world_T_approach=w_a, world_T_grasp=w_g, candidate=k, q_start=q0,
                      kind=kind, **info)
        approach = pl.ik(w_a, q0, budget)
        if not approach.success:
            return GraspPlan(False, _ik_reason("approach", obj, distance, approach), approach_ik=approach,
                             **common), approach.pos_error_m
        grasp = pl.ik(w_g, approach.q, budget)
        if not grasp.success:
            return GraspPlan(False, _ik_reason("grasp", obj, distance, grasp), approach_ik=approach, grasp_ik=grasp,
                             **common), grasp.pos_error_m
        near = tuple(o.name for o in before.obstacles_in_reach)
        common.update(approach_ik=approach, grasp_ik=grasp, obstacles_in_reach=near)

        def failed(segments: list[Segment], bad: Segment, **extra) -> tuple[GraspPlan, None]:
            return GraspPlan(False, failed_segment(bad), trajectory=bad.trajectory, collision=bad.collision,
                             segments=tuple(segments), **extra, **common), None

        # cheapest and most constrained first: the approach, then the hand, the lift and carry; the long
        # reach from the start last (the segments are returned in the order they are executed)
        approaching = pl.segment("approach", before, approach.q, grasp.q, OPEN, None)
        if approaching.collision.in_collision:
            return failed([approaching], approaching)
        if touch:  # the arm then folds back to the ready pose (kept at the approach pose if that collides)
            reach = reach_segments(pl, before, q0, w_a, approach.q, OPEN, None, budget)
            bad = next((s for s in reach if s.collision.in_collision), None)
            if bad is not None:
                return failed(reach + [approaching], bad)
            back = pl.segment("return", before, grasp.q, np.array(READY_CONFIGURATION), OPEN, None)
            segments = reach + [approaching] + ([back] if not back.collision.in_collision else [])
            return GraspPlan(True, "ok", trajectory=approaching.trajectory, collision=total_report(segments),
                             segments=tuple(segments), q_end=segments[-1].trajectory.goal if segments[-1] is back
                             else approach.q, **common), None
        closing = close_to_contact(robot, pl.w_T_b, grasp.q, coal.Box(*obj.size_xyz), obj.world_T_center())
        if len(closing.contacts) < MIN_TOUCHING_MOTORS:
            mm = ", ".join(f"{m.split('_')[1]} {d * 1000:.0f} mm" for m, d in zip(MOTORS, closing.distance_m))
            return GraspPlan(False, f"the fingers close without holding {obj.name} (the fingers of "
                                    f"{MIN_TOUCHING_MOTORS} motors must touch it; closest: {mm})",
                             trajectory=approaching.trajectory, segments=(approaching,), closing=closing,
                             **common), None
        hold = Hold(obj, w_g.actInv(obj.world_T_center()), closing.posture)
        after = pl.scene(holding(robot, hold))
        closed = after.check(grasp.q)
        if closed.in_collision:
            return GraspPlan(False, f"the closed hand collides at the grasp: {closed.describe()}",
                             trajectory=approaching.trajectory, collision=closed, segments=(approaching,),
                             closing=closing, **common), None
        lift = pl.ik(shifted(w_g, LIFT_M * up), grasp.q, budget)
        if not lift.success:
            return GraspPlan(False, _ik_reason("lift", obj, distance, lift), trajectory=approaching.trajectory,
                             segments=(approaching,), closing=closing, **common), lift.pos_error_m
        after_contact = [pl.segment("lift", after, grasp.q, lift.q, closing.posture, obj.name)]
        if not after_contact[0].collision.in_collision:
            after_contact.append(carry_segment(pl, after, lift.q, w_g, approach_distance, closing.posture, obj.name,
                                                budget))
        bad = next((s for s in after_contact if s.collision.in_collision), None)
        if bad is not None:
            return failed([approaching] + after_contact, bad, closing=closing)
        reach = reach_segments(pl, before, q0, w_a, approach.q, OPEN, None, budget)
        segments = reach + [approaching] + after_contact
        bad = next((s for s in reach if s.collision.in_collision), None)
        if bad is not None:
            return failed(segments, bad, closing=closing)
        return GraspPlan(True, "ok", trajectory=approaching.trajectory, collision=total_report(segments),
                         segments=tuple(segments), closing=closing, hold=hold, q_end=segments[-1].trajectory.goal,
                         **common), None

    return _candidates(attempt, obj, base_pose, info, quick_budget_s, time_budget_s, ik_retries)


def plan_place(
    robot: TiagoModel,
    hold: Hold,
    spot: GraspObject,
    base_pose: BasePose,
    *,
    obstacles: Sequence[WorldObstacle] = (),
    q_current: np.ndarray | None = None,
    heading: float | None = None,
    approach_distance: float = 0.10,
    rate_hz: float = 50.0,
    velocity_scale: float = 0.5,
    time_budget_s: float = 0.05,
    quick_budget_s: float = QUICK_IK_BUDGET_S,
    ik_retries: int = IK_RETRIES,
    max_sweep_m: float = DEFAULT_MAX_SWEEP_M,
) -> GraspPlan:
    """Put the held object at `spot` (its box at the placed pose): reach, insert, lower, open the hand, retreat.

    The object is held (part of the robot) until the hand opens at the place pose; then it is an
    obstacle at the spot for the retreat. obstacles must hold the receptacle's walls and door (e.g.
    `receptacle_walls`): the object and the hand may pass through neither. The hand turns with the
    same candidates as plan_grasp, about `heading` (world yaw of the fingers; default base → spot; for a
    receptacle the inward normal of its opening, `opening_heading`); the object keeps its place in the
    hand. q_current: the arm now (default READY_CONFIGURATION).
    """
    _, reach = arm_reach(robot)
    distance = shoulder_distance(robot, spot, base_pose)
    info = {"shoulder_distance_m": distance, "arm_reach_m": reach}
    if distance > reach:
        return GraspPlan(False, f"unreachable: the spot for {spot.name} is {distance:.2f} m from the shoulder, beyond "
                                f"the arm's {reach:.2f} m reach", base_pose, kind="place", **info)
    q0 = np.array(READY_CONFIGURATION) if q_current is None else robot.check_configuration(q_current)
    pl = SegmentPlanner(robot, base_pose, obstacles, rate_hz=rate_hz, velocity_scale=velocity_scale,
                        max_sweep_m=max_sweep_m)
    held_robot = holding(robot, hold)
    during = pl.scene(held_robot)
    failed = _start_check(during, q0, base_pose, info, "place")
    if failed is not None:
        return failed
    after = pl.scene(posed(robot, OPEN), (spot.as_obstacle(),))
    up = np.array([0.0, 0.0, 1.0])
    obj_T_grasp = hold.grasp_T_object.inverse()

    def attempt(k: int, budget: float) -> tuple[GraspPlan, float | None]:
        az, flip = GRASP_CANDIDATES[k]
        _, w_nominal = side_grasp_poses(spot, base_pose, azimuth_offset=az, flip=flip, heading=heading)
        # the hand's heading from the candidate, the object where the hold puts it relative to the hand
        w_obj = pin.SE3(w_nominal.rotation @ hold.grasp_T_object.rotation, spot.world_T_center().translation)
        w_place = w_obj * obj_T_grasp
        x = w_place.rotation[:, 0]
        w_above = shifted(w_place, PLACE_HOVER_M * up)
        w_pre = shifted(w_above, -approach_distance * x)
        common = dict(base_pose=base_pose, world_T_approach=w_pre, world_T_grasp=w_place, candidate=k, q_start=q0,
                      kind="place", **info)
        pre = pl.ik(w_pre, q0, budget)
        if not pre.success:
            return GraspPlan(False, _ik_reason("pre-place", spot, distance, pre), approach_ik=pre,
                             **common), pre.pos_error_m
        inserting, above = line_segments(pl, "insert", during, pre.q, w_pre, w_above, hold.posture, spot.name, budget)
        place = pl.ik(w_place, above.q, budget) if above.success else above
        if not place.success:
            return GraspPlan(False, _ik_reason("place", spot, distance, place), approach_ik=pre, grasp_ik=place,
                             **common), place.pos_error_m
        retreat = pl.ik(shifted(w_place, -approach_distance * x), place.q, budget)
        if not retreat.success:
            return GraspPlan(False, _ik_reason("retreat", spot, distance, retreat), approach_ik=pre, grasp_ik=place,
                             **common), retreat.pos_error_m
        near = tuple(o.name for o in during.obstacles_in_reach)
        common.update(approach_ik=pre, grasp_ik=place, obstacles_in_reach=near)

        def failed(segments: list[Segment], bad: Segment) -> tuple[GraspPlan, None]:
            return GraspPlan(False, failed_segment(bad), trajectory=bad.trajectory, collision=bad.collision,
                             segments=tuple(segments), **common), None

        # the short, constrained segments first; the long reach from the start last (returned in execution order)
        inside = inserting + [pl.segment("lower", during, above.q, place.q, hold.posture, spot.name)]
        bad = next((s for s in inside if s.collision.in_collision), None)
        if bad is not None:
            return failed(inside, bad)
        released = after.check(place.q)
        if released.in_collision:
            return GraspPlan(False, f"the open hand collides at the place pose: {released.describe()}",
                             segments=tuple(inside), collision=released, **common), None
        inside.append(pl.segment("retreat", after, place.q, retreat.q, OPEN, None))
        if inside[-1].collision.in_collision:
            return failed(inside, inside[-1])
        reach = reach_segments(pl, during, q0, w_pre, pre.q, hold.posture, spot.name, budget)
        segments = reach + inside
        bad = next((s for s in reach if s.collision.in_collision), None)
        if bad is not None:
            return failed(segments, bad)
        return GraspPlan(True, "ok", trajectory=inside[-2].trajectory, collision=total_report(segments),
                         segments=tuple(segments), q_end=retreat.q, **common), None

    # the hold fixes the hand's pose relative to the object: only the heading varies (a flip adds nothing)
    turns = [k for k, (_, flip) in enumerate(GRASP_CANDIDATES) if not flip]
    return _candidates(attempt, spot, base_pose, info, quick_budget_s, time_budget_s, ik_retries, turns)

