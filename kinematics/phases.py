"""The checked motions a grasp or placement is made of: each a collision-checked quintic (`Segment`).

The reach from the start (through a raised, pulled-back waypoint if the straight joint line collides),
a straight-line insertion, the carry of a held object; `SegmentPlanner` holds what they share (the
robot, the base pose, the obstacles, the scenes) and the planning IK, bounded by restart rounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pinocchio as pin

from kinematics.collision import DEFAULT_MAX_SWEEP_M, CollisionScene, WorldObstacle
from kinematics.collision_report import CollisionReport
from kinematics.grasp_poses import GRASP_FRAME, READY_CONFIGURATION, BasePose
from kinematics.hand import HandPosture
from kinematics.ik import IKResult, solve_ik
from kinematics.robot import TiagoModel
from kinematics.trajectory import Trajectory, quintic_trajectory

LIFT_M = 0.05
# Carry poses tried in turn (hand_grasping_frame in the base frame, fingers forward): the held object high
# (above table and microwave tops) and near the body, for driving; the fallback carry pose is the grasp
# lifted by LIFT_M + CARRY_RAISE_M and pulled back by the approach distance.
CARRY_POSITIONS: tuple[tuple[float, float, float], ...] = ((0.35, -0.25, 1.20), (0.30, -0.30, 1.15), (0.40, -0.20, 1.10))
CARRY_RAISE_M = 0.10
# A reach whose straight joint line collides goes through the pre-pose raised and pulled back by one of
# these (m, m), tried in turn.
VIA_OFFSETS: tuple[tuple[float, float], ...] = ((0.10, 0.15), (0.0, 0.15), (0.20, 0.25))
VIA_CONTINUITY_RAD = 0.5
# An insertion follows its straight line: a waypoint every LINE_STEP_M, each IK within this step of the last.
LINE_STEP_M = 0.05
LINE_CONTINUITY_RAD = 0.2


@dataclass(frozen=True)
class Segment:
    """One collision-checked quintic of a plan, with the hand posture and the held object during it."""

    name: str
    trajectory: Trajectory
    collision: CollisionReport
    hand: HandPosture
    held: str | None = None
    scene: CollisionScene | None = field(default=None, compare=False, repr=False)  # what it was checked against


# Planning IK is bounded by restart rounds, not by the clock, so a plan's verdict does not depend on the
# machine's load: a budget of b seconds allows b / RESTART_ROUND_S rounds (~0.25 ms each unloaded), with a
# wall-clock safety net far above it.
RESTART_ROUND_S = 0.00025
PLANNING_IK_SAFETY_S = 1.0


def planning_ik(robot: TiagoModel, base_T_target: pin.SE3, seed: np.ndarray, budget: float, **options) -> IKResult:
    """solve_ik of hand_grasping_frame with max_restarts = budget / RESTART_ROUND_S (deterministic under load)."""
    return solve_ik(robot, base_T_target, seed=seed, frame=GRASP_FRAME, time_budget_s=PLANNING_IK_SAFETY_S,
                    max_restarts=max(1, int(round(budget / RESTART_ROUND_S))), **options)


class SegmentPlanner:
    """Shared machinery of plan_grasp / plan_place for one robot, base pose and obstacle set."""

    def __init__(self, robot: TiagoModel, base_pose: BasePose, obstacles: Sequence[WorldObstacle], *, rate_hz: float,
                 velocity_scale: float, max_sweep_m: float) -> None:
        self.robot, self.base_pose, self.w_T_b = robot, base_pose, base_pose.world_T_base()
        self.obstacles = tuple(obstacles)
        self.rate_hz, self.velocity_scale, self.max_sweep_m = rate_hz, velocity_scale, max_sweep_m
        self._scenes: dict[tuple, CollisionScene] = {}

    def scene(self, robot: TiagoModel, extra: tuple[WorldObstacle, ...] = ()) -> CollisionScene:
        key = (id(robot), tuple(o.name for o in extra))
        if key not in self._scenes:
            self._scenes[key] = CollisionScene(robot, self.w_T_b, self.obstacles + extra)
        return self._scenes[key]

    def ik(self, world_T_target: pin.SE3, seed: np.ndarray, budget: float, **options) -> IKResult:
        """IK of the grasp frame at a world pose (`planning_ik`)."""
        return planning_ik(self.robot, self.w_T_b.actInv(world_T_target), seed, budget, **options)

    def segment(self, name: str, scene: CollisionScene, q_a: np.ndarray, q_b: np.ndarray, hand: HandPosture,
                held: str | None) -> Segment:
        """The quintic q_a → q_b, checked along its path (`check_quintic`)."""
        trajectory = quintic_trajectory(self.robot, q_a, q_b, rate_hz=self.rate_hz, velocity_scale=self.velocity_scale)
        return Segment(name, trajectory, check_quintic(scene, trajectory, self.max_sweep_m), hand, held, scene)


def check_quintic(scene: CollisionScene, trajectory: Trajectory, max_sweep_m: float = DEFAULT_MAX_SWEEP_M,
                  knot_sweep_m: float = 0.05) -> CollisionReport:
    """check_path over a rest-to-rest quintic's path, with knots every knot_sweep_m of sweep rather than every sample.

    A quintic's samples all lie on the joint-space line start → goal, so checking that line at knots
    is checking the same configurations (check_path subdivides to max_sweep_m between the knots);
    knots only keep its bounding-volume culling tight. `sample` is the first trajectory sample at or
    after the first contact.
    """
    q_a, q_b = trajectory.start, trajectory.goal
    delta = q_b - q_a
    n = max(2, int(math.ceil(scene.sweep_bound(q_a, q_b) / knot_sweep_m)) + 1)
    s = np.linspace(0.0, 1.0, n)
    report = scene.check_path(q_a + s[:, None] * delta, max_sweep_m=max_sweep_m)
    if report.sample is None:
        return report
    norm = float(delta @ delta)
    progress = (trajectory.positions - q_a) @ delta / norm if norm > 0 else np.ones(len(trajectory))
    hit = s[report.sample] - (1.0 / (n - 1) if report.sample > 0 else 0.0)  # the contact lies within the knot interval
    k = int(np.searchsorted(progress, hit - 1e-12))
    return CollisionReport(report.contacts, min(k, len(trajectory) - 1), report.checked_configurations,
                           report.max_sweep_m, report.pair_checks)


def failed_segment(seg: Segment) -> str:
    """Why a plan fails at a colliding segment, e.g. 'collision at sample 12 of the approach: arm_4_link with table1'."""
    report = seg.collision
    what = "self-collision" if report.self_collision else "collision"
    return f"{what} at sample {report.sample} of the {seg.name}: {report.summary()}"


def total_report(segments: Sequence[Segment]) -> CollisionReport:
    """One report over a plan's segments: the first contacts, the checks and pair tests summed."""
    contacts = next((s.collision.contacts for s in segments if s.collision.in_collision), ())
    return CollisionReport(contacts, None, sum(s.collision.checked_configurations for s in segments),
                           max((s.collision.max_sweep_m for s in segments), default=0.0),
                           sum(s.collision.pair_checks for s in segments))


def reach_segments(pl: SegmentPlanner, scene: CollisionScene, q0: np.ndarray, world_T_pre: pin.SE3, q_pre: np.ndarray,
                   hand: HandPosture, held: str | None, budget: float) -> list[Segment]:
    """start → pre-pose as one quintic; if that collides, through a waypoint: the pre-pose raised and pulled
    back (away from the object, out of a receptacle) by each of VIA_OFFSETS in turn.

    A waypoint's IK is seeded with the pre-pose's (continuity VIA_CONTINUITY_RAD, so the last leg is a
    short move); the direct segment is reported if no waypoint gives two collision-free legs.
    """
    direct = pl.segment("reach", scene, q0, q_pre, hand, held)
    if not direct.collision.in_collision:
        return [direct]
    x = world_T_pre.rotation[:, 0]
    vias = []
    for raise_m, back_m in VIA_OFFSETS:
        waypoint = shifted(world_T_pre, np.array([0.0, 0.0, raise_m]) - back_m * x)
        via = pl.ik(waypoint, q_pre, budget, continuity=VIA_CONTINUITY_RAD)
        if via.success:
            vias.append(via.q)
    for via in vias:
        first = pl.segment("reach (to a waypoint)", scene, q0, via, hand, held)
        if first.collision.in_collision:
            continue
        second = pl.segment("reach (on to the pre-pose)", scene, via, q_pre, hand, held)
        if not second.collision.in_collision:
            return [first, second]
    return [direct]


def line_segments(pl: SegmentPlanner, name: str, scene: CollisionScene, q_a: np.ndarray, w_a: pin.SE3, w_b: pin.SE3,
                  hand: HandPosture, held: str | None, budget: float) -> tuple[list[Segment], IKResult | None]:
    """The hand moved along the straight line w_a → w_b (same orientation): IK every LINE_STEP_M in path-following
    mode (seed the previous, continuity LINE_CONTINUITY_RAD), one quintic per step; (segments, last IK or the miss)."""
    n = max(1, int(math.ceil(np.linalg.norm(w_b.translation - w_a.translation) / LINE_STEP_M)))
    segments, q, ik = [], q_a, None
    for k in range(1, n + 1):
        w = pin.SE3(w_b.rotation, w_a.translation + (w_b.translation - w_a.translation) * k / n)
        ik = pl.ik(w, q, budget, continuity=LINE_CONTINUITY_RAD)
        if not ik.success:
            return segments, ik
        segments.append(pl.segment(name if n == 1 else f"{name} ({k}/{n})", scene, q, ik.q, hand, held))
        q = ik.q
    return segments, ik


def carry_segment(pl: SegmentPlanner, scene: CollisionScene, q_lift: np.ndarray, w_grasp: pin.SE3,
                  approach_distance: float, hand: HandPosture, held: str, budget: float) -> Segment:
    """lift → READY_CONFIGURATION with the object; if that collides, a carry pose near the body, the object
    held high (CARRY_POSITIONS, fingers forward); if none is reachable and collision-free, the lifted grasp
    pose raised by CARRY_RAISE_M and pulled back."""
    ready = pl.segment("carry", scene, q_lift, np.array(READY_CONFIGURATION), hand, held)
    if not ready.collision.in_collision:
        return ready
    up = 1.0 if w_grasp.rotation[2, 2] > 0 else -1.0  # the hold keeps the hand's spread axis vertical
    R = np.column_stack([[1.0, 0.0, 0.0], [0.0, up, 0.0], [0.0, 0.0, up]])
    for xyz in CARRY_POSITIONS:
        ik = planning_ik(pl.robot, pin.SE3(R, np.array(xyz)), q_lift, budget)
        if ik.success:
            seg = pl.segment("carry", scene, q_lift, ik.q, hand, held)
            if not seg.collision.in_collision:
                return seg
    w_c = shifted(w_grasp, np.array([0.0, 0.0, LIFT_M + CARRY_RAISE_M]) - approach_distance * w_grasp.rotation[:, 0])
    back = pl.ik(w_c, q_lift, budget)
    return pl.segment("carry", scene, q_lift, back.q if back.success else q_lift, hand, held)


def shifted(M: pin.SE3, world_offset: np.ndarray) -> pin.SE3:
    """M translated by a world-frame offset, its rotation kept."""
    return pin.SE3(M.rotation, M.translation + world_offset)

