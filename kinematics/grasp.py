"""Two-phase cup grasp (approach → grasp) for the Hey5 hand, and the search for a base pose it works from."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pinocchio as pin

from kinematics.chain import joint_path
from kinematics.collision import DEFAULT_MAX_SWEEP_M, CollisionReport, CollisionScene, WorldObstacle
from kinematics.errors import InvalidArgumentError
from kinematics.ik import IKResult, solve_ik, solve_ik_batch
from kinematics.robot import TiagoModel, as_se3, world_T_base
from kinematics.trajectory import Trajectory, quintic_trajectory

GRASP_FRAME = "hand_grasping_frame"  # 0.13 m in front of the palm; its x axis points out of the fingers
BASE_RADIUS_M = 0.27  # PMB2 footprint (base.stl is 0.527 × 0.520 m)
SHOULDER_FRAME = "arm_1_link"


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
class GraspPlan:
    """Outcome of plan_grasp: ok, why not, the two poses, their IK, the approach → grasp trajectory, collisions.

    candidate: index into GRASP_CANDIDATES of the plan (the one that worked, or the failure reported);
    obstacles_in_reach: names of the obstacles some robot geometry could reach from the base pose (the
    others cannot touch the robot and were not checked).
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


def side_grasp_poses(obj: GraspObject, base_pose: BasePose, *, approach_distance: float = 0.10,
                     azimuth_offset: float = 0.0, flip: bool = False) -> tuple[pin.SE3, pin.SE3]:
    """(world_T_approach, world_T_grasp) of hand_grasping_frame for a horizontal side grasp.

    The grasp frame sits on the object's vertical axis at half its height; its x axis (out of the
    fingers) is horizontal, pointing from the robot to the object, turned by azimuth_offset about the
    vertical; the fingers' spread axis (y) is vertical (down, or up if flip), as for a cup held from the
    side. The approach pose is approach_distance back along x.
    """
    centre = obj.world_T_center().translation
    heading = math.atan2(obj.y - base_pose.y, obj.x - base_pose.x) + azimuth_offset
    x_axis = np.array([math.cos(heading), math.sin(heading), 0.0])
    y_axis = np.array([0.0, 0.0, 1.0 if flip else -1.0])
    R = np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])
    grasp = pin.SE3(R, centre.copy())
    approach = pin.SE3(R, centre - approach_distance * x_axis)
    return approach, grasp


GRASP_CANDIDATES: tuple[tuple[float, bool], ...] = tuple(
    (az, flip) for az in (0.0, -0.4, 0.4, -0.8, 0.8) for flip in (False, True)
)
QUICK_IK_BUDGET_S = 0.002  # first pass: LM from the seed converges in ~1-2 ms when the pose is reachable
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
) -> GraspPlan:
    """Approach and grasp poses for obj seen from base_pose, IK for both, and a collision-free quintic approach → grasp.

    obstacles: world furniture (e.g. the table the cup stands on); the grasped object itself is not an
    obstacle (the hand must touch it). Obstacles out of every robot geometry's reach are dropped.
    q_current seeds the approach IK (default mid-range); the grasp IK is seeded with the approach
    solution. Candidate grasps (GRASP_CANDIDATES) turn the approach direction about the object's axis
    (0, ±0.4, ±0.8 rad) and flip the hand; they are tried one at a time and the first fully valid one
    is returned: approach and grasp IK with quick_budget_s each, the quintic, then the dense robot-vs-
    world and self-collision check (no robot point that could touch anything moves more than
    max_sweep_m between two checked configurations; both end poses fully checked). If no candidate
    works, the ik_retries candidates whose IK came closest get time_budget_s per IK.

    A grasp centre farther from the shoulder than the arm's reach bound (`arm_reach`) fails at once.
    On failure `ok` is False and `reason` says why, e.g. "unreachable: cup is 1.31 m from the shoulder,
    beyond the arm's 0.96 m reach", "unreachable: grasp pose of cup 0.90 m from the shoulder, best IK
    error 12 mm / 0.10 rad", "collision at sample 12 of the approach: arm_4_link with table1" or
    "self-collision at sample 3 of the approach: arm_7_link with torso_lift_link". A collision is
    reported in preference to an IK miss (the pose was reachable).
    """
    _, reach = arm_reach(robot)
    distance = shoulder_distance(robot, obj, base_pose)
    info = {"shoulder_distance_m": distance, "arm_reach_m": reach}
    if distance > reach:
        return GraspPlan(False, f"unreachable: {obj.name} is {distance:.2f} m from the shoulder, beyond the arm's "
                                f"{reach:.2f} m reach", base_pose, **info)
    w_T_b = base_pose.world_T_base()
    seed = robot.mid_configuration() if q_current is None else robot.check_configuration(q_current)
    scene: CollisionScene | None = None

    def attempt(k: int, budget: float) -> tuple[GraspPlan, float | None]:
        """Candidate k: (plan, IK error if an IK failed else None)."""
        nonlocal scene
        az, flip = GRASP_CANDIDATES[k]
        w_a, w_g = side_grasp_poses(obj, base_pose, approach_distance=approach_distance, azimuth_offset=az, flip=flip)
        approach = solve_ik(robot, w_T_b.actInv(w_a), seed=seed, frame=GRASP_FRAME, time_budget_s=budget)
        if not approach.success:
            return GraspPlan(False, _ik_reason("approach", obj, distance, approach), base_pose, w_a, w_g, approach,
                             candidate=k, **info), approach.pos_error_m
        grasp = solve_ik(robot, w_T_b.actInv(w_g), seed=approach.q, frame=GRASP_FRAME, time_budget_s=budget)
        if not grasp.success:
            return GraspPlan(False, _ik_reason("grasp", obj, distance, grasp), base_pose, w_a, w_g, approach, grasp,
                             candidate=k, **info), grasp.pos_error_m
        if scene is None:
            scene = CollisionScene(robot, w_T_b, tuple(obstacles))
        near = tuple(o.name for o in scene.obstacles_in_reach)
        trajectory = quintic_trajectory(robot, approach.q, grasp.q, rate_hz=rate_hz, velocity_scale=velocity_scale)
        report = scene.check_trajectory(trajectory, max_sweep_m=max_sweep_m)
        if report.in_collision:
            what = "self-collision" if report.self_collision else "collision"
            return GraspPlan(False, f"{what} at sample {report.sample} of the approach: {report.summary()}", base_pose,
                             w_a, w_g, approach, grasp, trajectory, report, k, obstacles_in_reach=near, **info), None
        return GraspPlan(True, "ok", base_pose, w_a, w_g, approach, grasp, trajectory, report, k,
                         obstacles_in_reach=near, **info), None

    collision_failure: GraspPlan | None = None
    misses: list[tuple[float, int, GraspPlan]] = []
    for k in range(len(GRASP_CANDIDATES)):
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
    **plan_kwargs,
) -> BasePoseSearch:
    """The first base pose (from propose_base_poses unless given) from which plan_grasp succeeds, with statistics.

    obj may depend on where the robot stands (a callable BasePose → GraspObject, e.g. the face of a
    door handle that looks at the base). obstacles are what the arm must miss (default: furniture; a
    callable BasePose → obstacles for a per-pose selection); furniture only places the footprint (and
    the rings, around obj). around: what the rings are centred on (default obj; needed for a callable
    obj without candidates).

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

    def plan_at(i: int, n_retries: int) -> GraspPlan:
        nonlocal tried, last
        obs = furniture if obstacles is None else (obstacles(poses[i]) if callable(obstacles) else obstacles)
        plan = plan_grasp(robot, targets[i], poses[i], obstacles=obs, ik_retries=n_retries, **plan_kwargs)
        tried += 1
        if not plan.ok:
            last = plan
        return plan

    order = within[:1]
    ik_misses: list[int] = []
    k = 0
    while k < min(len(within), max_plans):
        if k == 1 and rank:  # the first choice failed: rank the rest before planning them
            rest = within[1:] if rank_pool is None else within[1:1 + rank_pool]
            nominal = [poses[i].world_T_base().actInv(side_grasp_poses(targets[i], poses[i])[1]) for i in rest]
            screen = solve_ik_batch(robot, nominal, seed=plan_kwargs.get("q_current"), frame=GRASP_FRAME,
                                    restart_misses=False)
            order += [i for _, i in sorted(zip((not r.success for r in screen), rest))] + within[1 + len(rest):]
        elif k >= len(order):
            order = within
        i = order[k]
        plan = plan_at(i, 0)
        if plan.ok:
            return BasePoseSearch(plan, len(poses), len(within), tried, last)
        if plan.reason.startswith("unreachable: ") and plan.candidate is not None:
            ik_misses.append(i)
        k += 1
    if retries > 0:
        for i in ik_misses:
            plan = plan_at(i, retries)
            if plan.ok:
                return BasePoseSearch(plan, len(poses), len(within), tried, last)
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
