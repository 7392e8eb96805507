"""The whole Hey5 grasp and placement, each motion a collision-checked quintic, and the search for a base pose.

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

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import coal
import numpy as np
import pinocchio as pin

from kinematics.chain import joint_path
from kinematics.collision import DEFAULT_MAX_SWEEP_M, CollisionReport, CollisionScene, WorldObstacle
from kinematics.errors import InvalidArgumentError
from kinematics.hand import MOTORS, OPEN, Closing, HandPosture, close_to_contact, finger_joints, posed
from kinematics.ik import IKResult, solve_ik, solve_ik_batch
from kinematics.robot import Attached, TiagoModel, as_se3, world_T_base
from kinematics.trajectory import Trajectory, quintic_trajectory

GRASP_FRAME = "hand_grasping_frame"  # at the finger bases; x out of the fingers, y the palm normal, z across them
BASE_RADIUS_M = 0.27  # PMB2 footprint (base.stl is 0.527 × 0.520 m)
SHOULDER_FRAME = "arm_1_link"
# The default start and the pose the arm folds to between motions: raised in front of the body
# (hand_grasping_frame 0.35 m ahead of the base centre, 0.06 m right, 1.12 m high, fingers forward), above
# table tops. TIAGo's own "home" tuck (0.20, -1.34, -0.20, 1.94, -1.57, 1.37, 0) puts the model's extended
# little finger into the torso's hull, and joint-space lines from a low tuck swing the elbow into a table
# 0.5 m ahead (measured on the tests' scene).
READY_CONFIGURATION: tuple[float, ...] = (0.86, 0.101, -3.142, 1.591, 0.936, -1.277, -1.104)
# The open hand's collision geometry spans, in the grasp frame, y ≤ 0.007 m (thumb and palm front) and
# z from −0.084 m (little finger) to +0.114 m (thumb). The object's near face stands this far along y:
PALM_CLEARANCE_M = 0.012
# and the grasp frame sits this high above the object's bottom (spread axis up / down), so the open
# fingers clear the object's support by 1 cm.
FINGER_BELOW_M = (0.095, 0.125)
LIFT_M = 0.05
# Carry poses tried in turn (hand_grasping_frame in the base frame, fingers forward): the held object high
# (above table and microwave tops) and near the body, for driving; the fallback carry pose is the grasp
# lifted by LIFT_M + CARRY_RAISE_M and pulled back by the approach distance.
CARRY_POSITIONS: tuple[tuple[float, float, float], ...] = ((0.35, -0.25, 1.20), (0.30, -0.30, 1.15), (0.40, -0.20, 1.10))
CARRY_RAISE_M = 0.10
HELD_MARGIN_M = 0.001  # the held box is this much smaller per side: it rests on its support without penetrating
# A reach whose straight joint line collides goes through the pre-pose raised and pulled back by one of
# these (m, m), tried in turn.
VIA_OFFSETS: tuple[tuple[float, float], ...] = ((0.10, 0.15), (0.0, 0.15), (0.20, 0.25))
VIA_CONTINUITY_RAD = 0.5
# An insertion follows its straight line: a waypoint every LINE_STEP_M, each IK within this step of the last.
LINE_STEP_M = 0.05
LINE_CONTINUITY_RAD = 0.2
# A placement inserts the object this high above its spot (a microwave's cavity leaves the hand 8 mm),
# then lowers it.
PLACE_HOVER_M = 0.005
VIA_CONTINUITY_RAD = 0.5
# An insertion follows its straight line: a waypoint every LINE_STEP_M, each IK within this step of the last.
LINE_STEP_M = 0.05
LINE_CONTINUITY_RAD = 0.2
# A grasp holds when the fingers of this many of the 3 motors touch the object (force closure is not analysed).
MIN_TOUCHING_MOTORS = 2


@dataclass(frozen=True)
class GraspObject:
    """An object to grasp: world x, y, z of the bottom centre of its bounding box, yaw (rad), full size (m)."""

    name: str
    x: float
    y: float
    z: float
    yaw: float
    size_xyz: tuple[float, float, float]

    def __post_init__(self) -> None:
        values = [self.x, self.y, self.z, self.yaw, *self.size_xyz]
        if len(self.size_xyz) != 3 or not all(math.isfinite(v) for v in values) or min(self.size_xyz) <= 0:
            raise InvalidArgumentError(f"object {self.name!r}: pose must be finite and sizes positive")

    def world_T_center(self) -> pin.SE3:
        """Pose of the bounding box centre."""
        M = world_T_base(self.x, self.y, self.yaw)
        M.translation = np.array([self.x, self.y, self.z + 0.5 * self.size_xyz[2]])
        return M

    def as_obstacle(self) -> WorldObstacle:
        """The object's bounding box as a collision obstacle."""
        return WorldObstacle(self.name, self.world_T_center(), tuple(self.size_xyz))


@dataclass(frozen=True)
class BasePose:
    """Planar base pose in the home: x, y (m), yaw (rad)."""

    x: float
    y: float
    yaw: float

    def world_T_base(self) -> pin.SE3:
        """As an SE3."""
        return world_T_base(self.x, self.y, self.yaw)


@dataclass(frozen=True)
class Segment:
    """One collision-checked quintic of a plan, with the hand posture and the held object during it."""

    name: str
    trajectory: Trajectory
    collision: CollisionReport
    hand: HandPosture
    held: str | None = None
    scene: CollisionScene | None = field(default=None, compare=False, repr=False)  # what it was checked against


@dataclass(frozen=True)
class Hold:
    """What the hand holds after a grasp: the object, grasp_T_object and the closed posture."""

    obj: GraspObject
    grasp_T_object: pin.SE3
    posture: HandPosture


@dataclass(frozen=True)
class GraspPlan:
    """Outcome of plan_grasp / plan_place / plan_touch: ok, why not, the poses, their IK, the checked segments.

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


def _footprint_half(obj: GraspObject, direction: np.ndarray) -> float:
    """Half-extent of the object's footprint along a horizontal unit direction."""
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    return 0.5 * (abs(c * direction[0] + s * direction[1]) * obj.size_xyz[0]
                  + abs(-s * direction[0] + c * direction[1]) * obj.size_xyz[1])


def side_grasp_poses(obj: GraspObject, base_pose: BasePose, *, approach_distance: float = 0.10,
                     azimuth_offset: float = 0.0, flip: bool = False,
                     heading: float | None = None) -> tuple[pin.SE3, pin.SE3]:
    """(world_T_approach, world_T_grasp) of hand_grasping_frame for a side grasp with the palm beside the object.

    The fingers (x) point horizontally from the robot towards the object, turned by azimuth_offset about
    the vertical; their spread axis (z) is vertical (up, or down if flip), so the palm normal (y) is
    horizontal and the object's near face is PALM_CLEARANCE_M along it. The grasp frame is
    FINGER_BELOW_M above the object's bottom (as low as the fingers allow). The approach pose
    is approach_distance back along x: the open fingers slide past the object's side, not into it.
    heading: the fingers' direction (world yaw, before azimuth_offset) instead of base → object, e.g. into
    a receptacle's opening.
    """
    centre = obj.world_T_center().translation
    base_heading = math.atan2(obj.y - base_pose.y, obj.x - base_pose.x) if heading is None else heading
    heading = base_heading + azimuth_offset
    x_axis = np.array([math.cos(heading), math.sin(heading), 0.0])
    z_axis = np.array([0.0, 0.0, -1.0 if flip else 1.0])
    y_axis = np.cross(z_axis, x_axis)
    R = np.column_stack([x_axis, y_axis, z_axis])
    offset = _footprint_half(obj, y_axis) + PALM_CLEARANCE_M
    height = obj.z + FINGER_BELOW_M[int(flip)]
    p = np.array([centre[0], centre[1], height]) - offset * y_axis
    grasp = pin.SE3(R, p)
    return pin.SE3(R, p - approach_distance * x_axis), grasp


GRASP_CANDIDATES: tuple[tuple[float, bool], ...] = tuple(
    (az, flip) for az in (0.0, -0.4, 0.4, -0.8, 0.8) for flip in (False, True)
)
QUICK_IK_BUDGET_S = 0.002  # first pass: LM from the seed converges in well under 1 ms when the pose is reachable
IK_RETRIES = 3  # second pass: the full budget for this many of the closest IK misses


def _arm_reach(robot: TiagoModel) -> tuple[np.ndarray, float]:
    """(shoulder position in the base frame, bound on the shoulder → grasp-frame distance over every in-limit q).

    The bound is exact in the sense of a proof, not a sample: the sum of the joint offsets from
    arm_1_joint down to the grasp frame (triangle inequality; arm_1 turns about an axis through the
    shoulder), plus half the span of any prismatic joint above the shoulder (the shoulder is taken at
    mid-range).
    """
    model = robot.model
    frame = model.frames[robot.frame_id(GRASP_FRAME)]
    shoulder_joint = model.frames[robot.frame_id(SHOULDER_FRAME)].parentJoint
    reach = float(np.linalg.norm(frame.placement.translation))
    path = joint_path(model, frame.parentJoint)
    shoulder_at = path.index(shoulder_joint)
    reach += sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in path[shoulder_at + 1:])
    for j in path[:shoulder_at]:
        if model.joints[j].shortname()[-2] == "P":
            idx = model.joints[j].idx_q
            reach += 0.5 * float(model.upperPositionLimit[idx] - model.lowerPositionLimit[idx])
    shoulder = robot.fk(robot.mid_configuration(), SHOULDER_FRAME).translation.copy()
    return shoulder, reach


def arm_reach(robot: TiagoModel) -> tuple[np.ndarray, float]:
    """(base_T_shoulder translation, the arm's reach bound in m), computed once per robot."""
    return robot.cached("grasp.arm_reach", _arm_reach)


def shoulder_distance(robot: TiagoModel, obj: GraspObject, base_pose: BasePose) -> float:
    """Distance (m) from the shoulder to the object's grasp point (box centre) seen from base_pose."""
    shoulder, _ = arm_reach(robot)
    local = base_pose.world_T_base().actInv(obj.world_T_center().translation)
    return float(np.linalg.norm(local - shoulder))


def _ik_reason(what: str, obj: GraspObject, distance: float, ik: IKResult) -> str:
    return (f"unreachable: {what} pose of {obj.name} {distance:.2f} m from the shoulder, best IK error "
            f"{ik.pos_error_m * 1000:.0f} mm / {ik.rot_error_rad:.2f} rad")


def holding(robot: TiagoModel, hold: Hold) -> TiagoModel:
    """The robot with its fingers at the hold's posture and the held box attached to the grasp frame."""
    size = tuple(max(s - 2 * HELD_MARGIN_M, 1e-4) for s in hold.obj.size_xyz)
    T = hold.grasp_T_object
    key = (f"hand:{hold.posture.key}|held:{hold.obj.name}:{size}:"
           f"{np.round(T.homogeneous, 6).tobytes().hex()}")
    return robot.variant(key, finger_joints(robot, hold.posture),
                         (Attached(hold.obj.name, GRASP_FRAME, T, coal.Box(*size)),))


# Planning IK is bounded by restart rounds, not by the clock, so a plan's verdict does not depend on the
# machine's load: a budget of b seconds allows b / RESTART_ROUND_S rounds (~0.25 ms each unloaded), with a
# wall-clock safety net far above it.
RESTART_ROUND_S = 0.00025
PLANNING_IK_SAFETY_S = 1.0


def planning_ik(robot: TiagoModel, base_T_target: pin.SE3, seed: np.ndarray, budget: float, **options) -> IKResult:
    """solve_ik of hand_grasping_frame with max_restarts = budget / RESTART_ROUND_S (deterministic under load)."""
    return solve_ik(robot, base_T_target, seed=seed, frame=GRASP_FRAME, time_budget_s=PLANNING_IK_SAFETY_S,
                    max_restarts=max(1, int(round(budget / RESTART_ROUND_S))), **options)


class _Planner:
    """Shared machinery of plan_grasp / plan_place / plan_touch for one robot, base pose and obstacle set."""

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


def _failed_segment(seg: Segment) -> str:
    report = seg.collision
    what = "self-collision" if report.self_collision else "collision"
    return f"{what} at sample {report.sample} of the {seg.name}: {report.summary()}"


def _total(segments: Sequence[Segment]) -> CollisionReport:
    contacts = next((s.collision.contacts for s in segments if s.collision.in_collision), ())
    return CollisionReport(contacts, None, sum(s.collision.checked_configurations for s in segments),
                           max((s.collision.max_sweep_m for s in segments), default=0.0),
                           sum(s.collision.pair_checks for s in segments))


def _start_check(pl: _Planner, scene: CollisionScene, q: np.ndarray, base: BasePose, info: dict,
                 kind: str) -> GraspPlan | None:
    report = scene.check(q)
    if not report.in_collision:
        return None
    what = "self-collision" if report.self_collision else "collision"
    return GraspPlan(False, f"start configuration in {what}: {report.describe()}", base, collision=report,
                     q_start=q, kind=kind, **info)


def _reach_segments(pl: _Planner, scene: CollisionScene, q0: np.ndarray, world_T_pre: pin.SE3, q_pre: np.ndarray,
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
        waypoint = _shifted(world_T_pre, np.array([0.0, 0.0, raise_m]) - back_m * x)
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


def _line_segments(pl: _Planner, name: str, scene: CollisionScene, q_a: np.ndarray, w_a: pin.SE3, w_b: pin.SE3,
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


def _carry_segment(pl: _Planner, scene: CollisionScene, q_lift: np.ndarray, w_grasp: pin.SE3, approach_distance: float,
                   hand: HandPosture, held: str, budget: float) -> Segment:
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
    w_c = _shifted(w_grasp, np.array([0.0, 0.0, LIFT_M + CARRY_RAISE_M]) - approach_distance * w_grasp.rotation[:, 0])
    back = pl.ik(w_c, q_lift, budget)
    return pl.segment("carry", scene, q_lift, back.q if back.success else q_lift, hand, held)


def _shifted(M: pin.SE3, world_offset: np.ndarray) -> pin.SE3:
    return pin.SE3(M.rotation, M.translation + world_offset)


def _candidates(attempt: Callable[[int, float], tuple[GraspPlan, float | None]], obj: GraspObject, base_pose: BasePose,
                info: dict, quick_budget_s: float, time_budget_s: float, ik_retries: int,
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
    pl = _Planner(robot, base_pose, obstacles, rate_hz=rate_hz, velocity_scale=velocity_scale, max_sweep_m=max_sweep_m)
    open_hand = posed(robot, OPEN)
    before = pl.scene(open_hand, () if touch else (obj.as_obstacle(),))
    failed = _start_check(pl, before, q0, base_pose, info, kind)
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
            return GraspPlan(False, _failed_segment(bad), trajectory=bad.trajectory, collision=bad.collision,
                             segments=tuple(segments), **extra, **common), None

        # cheapest and most constrained first: the approach, then the hand, the lift and carry; the long
        # reach from the start last (the segments are returned in the order they are executed)
        approaching = pl.segment("approach", before, approach.q, grasp.q, OPEN, None)
        if approaching.collision.in_collision:
            return failed([approaching], approaching)
        if touch:  # the arm then folds back to the ready pose (kept at the approach pose if that collides)
            reach = _reach_segments(pl, before, q0, w_a, approach.q, OPEN, None, budget)
            bad = next((s for s in reach if s.collision.in_collision), None)
            if bad is not None:
                return failed(reach + [approaching], bad)
            back = pl.segment("return", before, grasp.q, np.array(READY_CONFIGURATION), OPEN, None)
            segments = reach + [approaching] + ([back] if not back.collision.in_collision else [])
            return GraspPlan(True, "ok", trajectory=approaching.trajectory, collision=_total(segments),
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
        lift = pl.ik(_shifted(w_g, LIFT_M * up), grasp.q, budget)
        if not lift.success:
            return GraspPlan(False, _ik_reason("lift", obj, distance, lift), trajectory=approaching.trajectory,
                             segments=(approaching,), closing=closing, **common), lift.pos_error_m
        after_contact = [pl.segment("lift", after, grasp.q, lift.q, closing.posture, obj.name)]
        if not after_contact[0].collision.in_collision:
            after_contact.append(_carry_segment(pl, after, lift.q, w_g, approach_distance, closing.posture, obj.name,
                                                budget))
        bad = next((s for s in after_contact if s.collision.in_collision), None)
        if bad is not None:
            return failed([approaching] + after_contact, bad, closing=closing)
        reach = _reach_segments(pl, before, q0, w_a, approach.q, OPEN, None, budget)
        segments = reach + [approaching] + after_contact
        bad = next((s for s in reach if s.collision.in_collision), None)
        if bad is not None:
            return failed(segments, bad, closing=closing)
        return GraspPlan(True, "ok", trajectory=approaching.trajectory, collision=_total(segments),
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
    pl = _Planner(robot, base_pose, obstacles, rate_hz=rate_hz, velocity_scale=velocity_scale, max_sweep_m=max_sweep_m)
    held_robot = holding(robot, hold)
    during = pl.scene(held_robot)
    failed = _start_check(pl, during, q0, base_pose, info, "place")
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
        w_above = _shifted(w_place, PLACE_HOVER_M * up)
        w_pre = _shifted(w_above, -approach_distance * x)
        common = dict(base_pose=base_pose, world_T_approach=w_pre, world_T_grasp=w_place, candidate=k, q_start=q0,
                      kind="place", **info)
        pre = pl.ik(w_pre, q0, budget)
        if not pre.success:
            return GraspPlan(False, _ik_reason("pre-place", spot, distance, pre), approach_ik=pre,
                             **common), pre.pos_error_m
        inserting, above = _line_segments(pl, "insert", during, pre.q, w_pre, w_above, hold.posture, spot.name, budget)
        place = pl.ik(w_place, above.q, budget) if above.success else above
        if not place.success:
            return GraspPlan(False, _ik_reason("place", spot, distance, place), approach_ik=pre, grasp_ik=place,
                             **common), place.pos_error_m
        retreat = pl.ik(_shifted(w_place, -approach_distance * x), place.q, budget)
        if not retreat.success:
            return GraspPlan(False, _ik_reason("retreat", spot, distance, retreat), approach_ik=pre, grasp_ik=place,
                             **common), retreat.pos_error_m
        near = tuple(o.name for o in during.obstacles_in_reach)
        common.update(approach_ik=pre, grasp_ik=place, obstacles_in_reach=near)

        def failed(segments: list[Segment], bad: Segment) -> tuple[GraspPlan, None]:
            return GraspPlan(False, _failed_segment(bad), trajectory=bad.trajectory, collision=bad.collision,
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
        reach = _reach_segments(pl, during, q0, w_pre, pre.q, hold.posture, spot.name, budget)
        segments = reach + inside
        bad = next((s for s in reach if s.collision.in_collision), None)
        if bad is not None:
            return failed(segments, bad)
        return GraspPlan(True, "ok", trajectory=inside[-2].trajectory, collision=_total(segments),
                         segments=tuple(segments), q_end=retreat.q, **common), None

    # the hold fixes the hand's pose relative to the object: only the heading varies (a flip adds nothing)
    turns = [k for k, (_, flip) in enumerate(GRASP_CANDIDATES) if not flip]
    return _candidates(attempt, spot, base_pose, info, quick_budget_s, time_budget_s, ik_retries, turns)


def _opening_face(R: np.ndarray, size_xyz: Sequence[float], open_towards: np.ndarray) -> tuple[int, float]:
    """(axis 0/1, sign) of the box's side face that open_towards (world xy, from the centre) exits through."""
    local = R.T @ np.array([open_towards[0], open_towards[1], 0.0])
    axis = 0 if abs(local[0]) / size_xyz[0] >= abs(local[1]) / size_xyz[1] else 1
    return axis, 1.0 if local[axis] >= 0 else -1.0


def opening_heading(world_T_box: pin.SE3, size_xyz: Sequence[float], open_towards: np.ndarray) -> float:
    """World yaw pointing into the receptacle through the opening `receptacle_walls` leaves (its inward normal)."""
    R = as_se3(world_T_box).rotation
    axis, sign = _opening_face(R, size_xyz, open_towards)
    inward = -sign * R[:, axis]
    return math.atan2(inward[1], inward[0])


def receptacle_walls(name: str, world_T_box: pin.SE3, size_xyz: tuple[float, float, float],
                     inner_xyz: tuple[float, float, float], open_towards: np.ndarray, *,
                     door: bool = True, door_thickness_m: float = 0.02) -> list[WorldObstacle]:
    """A closed receptacle's box (centre world_T_box, outer size) as walls around its cavity (inner size,
    centred), open on the side face the direction `open_towards` (world xy) leaves the box through (the face
    `geometry.handle_point` puts a handle on); with door, the open
    door as a panel hinged at that face's left edge (seen from outside), swung 90° out.
    """
    R = as_se3(world_T_box).rotation
    c = as_se3(world_T_box).translation
    outer, inner = np.asarray(size_xyz, dtype=float), np.asarray(inner_xyz, dtype=float)
    if np.any(inner <= 0) or np.any(inner >= outer):
        raise InvalidArgumentError(f"receptacle {name!r}: the cavity must lie inside the box")
    axis, sign = _opening_face(R, outer, open_towards)
    walls = []
    wall = 0.5 * (outer - inner)
    for a in range(3):
        for s in (-1.0, 1.0):
            if a == axis and s == sign:
                continue  # the opening
            size = outer.copy()
            size[a] = wall[a]
            centre = np.zeros(3)
            centre[a] = s * (0.5 * outer[a] - 0.5 * wall[a])
            walls.append(WorldObstacle(f"{name}.wall{'xyz'[a]}{'+' if s > 0 else '-'}", pin.SE3(R, c + R @ centre),
                                       tuple(size)))
    if door:
        other = 1 - axis
        normal = np.zeros(3)
        normal[axis] = sign
        side = np.zeros(3)
        # the left edge seen from outside, looking in along -normal: left = up × (-normal)
        side[other] = np.cross(np.array([0.0, 0.0, 1.0]), -normal)[other]
        width = outer[other]
        centre = normal * (0.5 * outer[axis] + 0.5 * width) + side * (0.5 * width + 0.5 * door_thickness_m)
        size = np.zeros(3)
        size[axis], size[other], size[2] = width, door_thickness_m, outer[2]
        walls.append(WorldObstacle(f"{name}.door", pin.SE3(R, c + R @ centre), tuple(size)))
    return walls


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
