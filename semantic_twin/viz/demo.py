"""The main job's recording: the paper lab, the planning answers and the heat-the-cup plan from task feasibility
(`semantic_twin.tasks`) played over time — TIAGo opens the microwave, drives to table2, grasps the cup (approach,
then grasp), carries it to the microwave, puts it inside, closes the door and switches the microwave on.

Each step's effects are the ones `semantic_twin.tasks.effects.apply_step` computes (what `simulate` applies),
written to a fork of the home with `apply_changes` at the step's end time, so relations are re-derived and the
semantic layer (labels, colours, arrows, map) changes then. If the task is infeasible the reason is logged as
a TextLog (WARN) and the recording shows only the cup grasp.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from . import paths
from .blueprint import twin_blueprint
from .household import is_robot
from .physical import log_contacts, log_grasp_poses, log_planned_path, send_ee_path, send_joint_series
from .robot import RobotView
from .scene import SceneLog
from .semantic import LABEL_LIFT_M

APP_ID = "semantic_twin"
GRASP_TARGET = "cup"
TASK = ("heat", GRASP_TARGET)
GRASP_FRAME = "hand_grasping_frame"
DRIVE_SPEED_M_S = 0.4
RATE_HZ = 50.0
STEP_S = 1.0  # open / close / toggle / place: the state changes at the end of the step


@dataclass
class DemoSummary:
    """What the recording holds and when (seconds on the `time` timeline)."""

    path: Path
    grasp_ok: bool = False
    grasp_reason: str = ""
    base_pose: tuple[float, float, float] | None = None  # where the grasp was made from
    drive: tuple[float, float] = (0.0, 0.0)  # the drive to the grasp base pose
    approach: tuple[float, float] = (0.0, 0.0)
    grasp: tuple[float, float] = (0.0, 0.0)
    approach_samples: int = 0
    grasp_samples: int = 0
    task: str = ""
    feasible: bool | None = None
    feasibility_reason: str = ""
    plan_steps: list[tuple[float, str]] = field(default_factory=list)  # (time its effects apply, step) per step
    step_spans: list[tuple[float, float, str, dict]] = field(default_factory=list)  # (start, end, text, as_dict)
    plan_skipped: str = ""  # why the task plan is not in the recording ("" when it is)
    end_time: float = 0.0
    seconds: float = 0.0


def new_recording(recording_id: str | None = None) -> rr.RecordingStream:
    """A recording stream for the twin (no global recording), on the one `time` timeline (no log_time)."""
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    rec.set_log_time_enabled(False)
    return rec


def _robot_object(world, home: str):
    robots = [o for o in world.objects(home) if is_robot(o)]
    return robots[0] if robots else None


def _furniture(objects, target_id: str):
    """Obstacles for the grasp: the supporting furniture of the target plus every floor-standing object."""
    from kinematics.grasp import GraspObject

    out = []
    for o in objects:
        if o.id == target_id or is_robot(o) or o.pose.z > 0.01:
            continue
        out.append(GraspObject(o.id, o.pose.x, o.pose.y, o.pose.z, o.pose.yaw,
                               (o.size.x, o.size.y, o.size.z)).as_obstacle())
    return out


def plan_cup_grasp(robot, world, home: str, target_id: str = GRASP_TARGET):
    """A grasp plan for the target from the base pose nearest the robot that works (None if none does).

    The robot's own base pose is tried first; then candidate poses around the target, nearest first.
    """
    from kinematics.grasp import BasePose, GraspObject, find_base_pose, plan_grasp, propose_base_poses

    t = world.get(home, target_id)
    target = GraspObject(t.id, t.pose.x, t.pose.y, t.pose.z, t.pose.yaw, (t.size.x, t.size.y, t.size.z))
    obstacles = _furniture(world.objects(home), target_id)
    me = _robot_object(world, home)
    start = BasePose(me.pose.x, me.pose.y, me.pose.yaw) if me else BasePose(t.pose.x, t.pose.y + 0.8, -math.pi / 2)
    plan = plan_grasp(robot, target, start, obstacles=obstacles, rate_hz=RATE_HZ)
    if plan.ok:
        return plan, start
    candidates = sorted(propose_base_poses(target, obstacles),
                        key=lambda b: math.hypot(b.x - start.x, b.y - start.y) + 0.1 * abs(
                            math.atan2(math.sin(b.yaw - start.yaw), math.cos(b.yaw - start.yaw))))
    found = find_base_pose(robot, target, obstacles, candidates=candidates, max_plans=20, rate_hz=RATE_HZ)
    return (found if found is not None else plan), start


def carry_configuration(robot, plan, lift_m: float = 0.25) -> np.ndarray:
    """The arm's configuration while driving: the approach pose lifted by lift_m (hand above the table).

    Falls back to the mid-range configuration if the lifted pose has no IK solution.
    """
    from kinematics.ik import solve_ik

    base_T_approach = plan.base_pose.world_T_base().actInv(plan.world_T_approach)
    lifted = base_T_approach.copy()
    lifted.translation = lifted.translation + np.array([0.0, 0.0, lift_m])
    ik = solve_ik(robot, lifted, seed=plan.approach_ik.q, frame=GRASP_FRAME, time_budget_s=0.05)
    return ik.q if ik.success else robot.mid_configuration()


def _drive(view: RobotView, start, goal, q_full: np.ndarray, t0: float) -> tuple[np.ndarray, list, np.ndarray]:
    """Times, base poses and base positions of a straight drive (turn, go, turn), quintic-timed."""
    from kinematics.robot import world_T_base
    from kinematics.trajectory import quintic_profile

    dist = math.hypot(goal.x - start.x, goal.y - start.y)
    duration = max(1.0, 1.875 * dist / DRIVE_SPEED_M_S)
    n = int(math.ceil(duration * RATE_HZ)) + 1
    tau = np.linspace(0.0, 1.0, n)
    s = quintic_profile(tau)[0]
    dyaw = math.atan2(math.sin(goal.yaw - start.yaw), math.cos(goal.yaw - start.yaw))
    xs = start.x + s * (goal.x - start.x)
    ys = start.y + s * (goal.y - start.y)
    yaws = start.yaw + s * dyaw
    bases = [world_T_base(x, y, yw) for x, y, yw in zip(xs, ys, yaws)]
    return t0 + tau * duration, bases, np.column_stack([xs, ys, np.full(n, 0.01)])


def _grasp_object(o):
    from kinematics.grasp import GraspObject

    return GraspObject(o.id, o.pose.x, o.pose.y, o.pose.z, o.pose.yaw, (o.size.x, o.size.y, o.size.z))


class _Player:
    """Plays atomic task steps (`semantic_twin.tasks.Step`) on the timeline, on a fork of the home.

    The robot is drawn by `RobotView` (arm configuration `q`, base pose `base`); everything else comes from
    the fork's change notifications through the `SceneLog`. A held object's box and label follow the hand.
    """

    def __init__(self, rec, twin, home: str, robot, view: RobotView, scene: SceneLog, summary: DemoSummary,
                 q_chain: np.ndarray, t0: float) -> None:
        from kinematics.grasp import BasePose

        self.rec, self.twin, self.home = rec, twin, home
        self.robot, self.view, self.scene, self.summary = robot, view, scene, summary
        self.q = np.asarray(q_chain, dtype=float)
        me = _robot_object(twin, home)
        self.robot_id = me.id if me else None
        self.base = BasePose(me.pose.x, me.pose.y, me.pose.yaw) if me else BasePose(0.0, 0.0, 0.0)
        self.t = float(t0)
        self.held: str | None = None
        self.grasps: dict[int, Any] = {}  # step index → precomputed kinematics.grasp.GraspPlan

    # --- helpers ------------------------------------------------------------------------------
    def _w_T_b(self, base=None):
        return (base or self.base).world_T_base()

    def _send_held(self, times: np.ndarray, hand: np.ndarray) -> None:
        """The held object's box centre and label at the hand positions (send_columns, one row per time)."""
        o = self.twin.get(self.home, self.held)
        times = np.asarray(times, dtype=float)
        hand = np.atleast_2d(np.asarray(hand, dtype=np.float32))
        index = [paths.time_column(times)]
        self.rec.send_columns(f"{paths.OBJECTS}/{o.id}", indexes=index,
                              columns=rr.Transform3D.columns(translation=hand))
        label = hand + np.array([0.0, 0.0, 0.5 * o.size.z + LABEL_LIFT_M], dtype=np.float32)
        self.rec.send_columns(f"{paths.LABELS}/{o.id}", indexes=index,
                              columns=rr.Points3D.columns(positions=label).partition(np.ones(len(times), dtype=np.int32)))

    def _hand(self, q_full: np.ndarray, bases) -> np.ndarray:
        if not isinstance(bases, list):
            return self.view.frame_positions(q_full, bases, GRASP_FRAME)
        return np.array([self.view.frame_positions(q[None], b, GRASP_FRAME)[0] for q, b in zip(q_full, bases)])

    def _apply(self, step) -> None:
        """The step's effects (tasks.effects.apply_step, as simulate applies them) written to the fork now."""
        from semantic_twin.tasks.effects import apply_step

        objects = {o.id: o for o in self.twin.objects(self.home)}
        touched = apply_step(self.twin.ontology, objects, step, self.robot_id)
        if touched:
            self.twin.apply_changes(self.home, {oid: objects[oid] for oid in sorted(touched)})
        self.held = next((o.id for o in self.twin.objects(self.home) if o.state.get("isPickedUp") is True), None)
        if self.held is not None:  # the twin keeps a held object on top of the robot's box: draw it in the hand
            q_full = self.view.full_configuration(self.q)[None]
            self._send_held(np.array([self.t]), self._hand(q_full, self._w_T_b()))

    # --- steps --------------------------------------------------------------------------------
    def play(self, steps: Sequence[Any], label: str = "") -> None:
        n = len(steps)
        for i, step in enumerate(steps):
            start = self.t
            paths.set_time(self.rec, start)
            self.rec.log(paths.PLAN, rr.TextLog(f"{label}step {i + 1}/{n}: {step}", level=rr.TextLogLevel.INFO))
            if step.action == "move_base":
                self._move_base(step)
            elif step.action == "pick":
                self._pick(i, step)
            else:
                self.t += STEP_S
            paths.set_time(self.rec, self.t)
            self._apply(step)
            self.summary.plan_steps.append((self.t, str(step)))
            self.summary.step_spans.append((start, self.t, str(step), step.as_dict()))

    def _move_base(self, step) -> None:
        from kinematics.grasp import BasePose

        goal = BasePose(float(step.args["x"]), float(step.args["y"]), float(step.args["yaw"]))
        q_full = self.view.full_configuration(self.q)
        times, bases, base_xyz = _drive(self.view, self.base, goal, q_full, self.t)
        paths.set_time(self.rec, self.t)
        log_planned_path(self.rec, "drive", base_xyz)
        q_all = np.repeat(q_full[None], len(times), axis=0)
        self.view.send_motion(self.rec, times, q_all, bases)
        if self.held is not None:
            self._send_held(times, self._hand(q_all, bases))
        if self.summary.drive == (0.0, 0.0):
            self.summary.drive = (self.t, float(times[-1]))
        self.base = goal
        self.t = float(times[-1])

    def plan_pick(self, i: int, step, base) -> Any:
        """The arm motion for a pick step from `base` (kinematics.grasp.plan_grasp), cached per step."""
        from kinematics.grasp import plan_grasp

        if i not in self.grasps:
            target = _grasp_object(self.twin.get(self.home, step.object))
            obstacles = _furniture(self.twin.objects(self.home), step.object)
            self.grasps[i] = plan_grasp(self.robot, target, base, obstacles=obstacles, rate_hz=RATE_HZ)
        return self.grasps[i]

    def _pick(self, i: int, step) -> None:
        from kinematics.collision import CollisionScene
        from kinematics.trajectory import quintic_trajectory

        plan = self.plan_pick(i, step, self.base)
        s = self.summary
        s.grasp_ok, s.grasp_reason = plan.ok, plan.reason
        if not plan.ok:  # feasibility said yes with its own checks; the arm motion for the picture could not be made
            paths.set_time(self.rec, self.t)
            self.rec.log(paths.PLAN, rr.TextLog(f"{step}: no arm motion drawn ({plan.reason})",
                                                level=rr.TextLogLevel.WARN))
            self.t += STEP_S
            return
        s.base_pose = (self.base.x, self.base.y, self.base.yaw)
        w_T_b = self._w_T_b()
        self.t += 0.5
        paths.set_time(self.rec, self.t)
        log_grasp_poses(self.rec, plan.world_T_approach, plan.world_T_grasp)
        to_approach = quintic_trajectory(self.robot, self.q, plan.approach_ik.q, rate_hz=RATE_HZ, velocity_scale=0.5)
        segments = [("approach", to_approach), ("grasp", plan.trajectory)]
        check = CollisionScene(self.robot, w_T_b, tuple(_furniture(self.twin.objects(self.home), step.object)))
        for name, traj in segments:
            q_full = np.array([self.view.full_configuration(q) for q in traj.positions])
            log_planned_path(self.rec, name, self.view.frame_positions(q_full, w_T_b, GRASP_FRAME))
        for name, traj in segments:
            self.t += 0.5
            q_full = np.array([self.view.full_configuration(q) for q in traj.positions])
            times = self.t + traj.times
            self.view.send_motion(self.rec, times, q_full, w_T_b)
            send_ee_path(self.rec, times, self.view.frame_positions(q_full, w_T_b, GRASP_FRAME))
            send_joint_series(self.rec, times, traj.joint_names, traj.positions)
            report = check.check_trajectory(traj)
            if report.in_collision:
                k = min(report.sample or 0, len(traj) - 1)
                paths.set_time(self.rec, float(times[k]))
                lt, _ = self.view.link_poses(q_full[k], w_T_b)
                log_contacts(self.rec, report.contacts, dict(zip(self.view.links, lt)))
            if name == "approach":
                s.approach, s.approach_samples = (self.t, float(times[-1])), len(traj)
            else:
                s.grasp, s.grasp_samples = (self.t, float(times[-1])), len(traj)
            self.t = float(times[-1])
        self.q = np.asarray(plan.trajectory.positions[-1], dtype=float)


def plan_task(world, home: str, action: str = TASK[0], obj: str = TASK[1]):
    """Task feasibility (`semantic_twin.tasks.Planner`) for the demo's task on the world as it is."""
    from semantic_twin.tasks import Planner

    return Planner(world).feasibility(home, action, obj)


def record_demo(world, home: str, out: Path | str, *, robot=None, answers: Sequence | None = None,
                task: tuple[str, str] | None = TASK, feasibility=None,
                rec: rr.RecordingStream | None = None) -> DemoSummary:
    """Write the demo recording to `out` (.rrd). `world` is not changed (the timeline plays on a fork).

    task: (action, object) asked of task feasibility (default heat cup; None: only the cup grasp).
    feasibility: a precomputed `FeasibilityResult` for it (default: planned here on the fork).
    answers: the planning answers (default: report.planning_answers).
    """
    from kinematics.grasp import BasePose
    from kinematics.robot import TiagoModel
    from semantic_twin.app.report import planning_answers
    from semantic_twin.tasks import Step

    from .semantic import log_questions

    started = time.perf_counter()
    out = Path(out)
    summary = DemoSummary(out)
    robot = robot or TiagoModel()
    view = RobotView(robot)
    twin = world.fork(home)

    if rec is None:
        rec = new_recording()
    rec.save(str(out))
    rec.send_blueprint(twin_blueprint())

    paths.set_time(rec, 0.0)
    view.log_geometry(rec)
    scene = SceneLog(twin.objects(home), twin.home_label(home))
    scene.log_all(rec)
    log_questions(rec, answers if answers is not None else planning_answers(twin, home))

    # the task plan (on the home as it is at t = 0) or, if there is none, just the cup grasp
    steps: list[Any] = []
    if task is not None:
        summary.task = f"{task[0]}({task[1]})"
        result = feasibility if feasibility is not None else plan_task(twin, home, *task)
        summary.feasible, summary.feasibility_reason = result.feasible, result.reason
        if result.feasible:
            steps = list(result.plan)
        else:
            summary.plan_skipped = f"{summary.task} is infeasible: {result.reason}"
    else:
        summary.plan_skipped = "no task requested"

    player = _Player(rec, twin, home, robot, view, scene, summary, robot.mid_configuration(), 0.5)
    label = f"{summary.task} " if steps else "cup grasp "
    if not steps:  # the grasp alone: drive to the nearest base pose it works from, then pick
        plan, _start = plan_cup_grasp(robot, twin, home)
        if plan.ok:
            b = plan.base_pose
            steps = [Step("move_base", None, {"x": b.x, "y": b.y, "yaw": b.yaw}),
                     Step("pick", GRASP_TARGET, {"from": twin.get(home, GRASP_TARGET).relations.on_top_of})]
            player.grasps[1] = plan
        else:
            summary.grasp_reason = plan.reason
    # the arm's carry pose (the approach lifted) from the first pick's grasp plan, from the base it is made from
    base = player.base
    for i, step in enumerate(steps):
        if step.action == "move_base":
            base = BasePose(float(step.args["x"]), float(step.args["y"]), float(step.args["yaw"]))
        elif step.action == "pick":
            grasp = player.plan_pick(i, step, base)
            if grasp.ok:
                player.q = carry_configuration(robot, grasp)
            break
    view.log_pose(rec, view.full_configuration(player.q), player.base.world_T_base())

    listener = lambda _home, changes: scene.apply(rec, changes)  # noqa: E731
    twin.add_listener(listener)
    if summary.plan_skipped:
        rec.log(paths.PLAN, rr.TextLog(summary.plan_skipped, level=rr.TextLogLevel.WARN))
    if steps:
        player.play(steps, label)
    elif not summary.plan_skipped:
        summary.plan_skipped = "nothing to play"
    if not steps:
        paths.set_time(rec, player.t)
        rec.log(paths.PLAN, rr.TextLog(f"cup grasp: {summary.grasp_reason}", level=rr.TextLogLevel.WARN))
    summary.end_time = player.t
    twin.remove_listener(listener)
    twin.close()
    rec.flush()
    rec.disconnect()
    summary.seconds = time.perf_counter() - started
    return summary
