"""The main job's recording: the paper lab, the planning answers and the heat-the-cup plan from task feasibility
(`semantic_twin.tasks`) played over time — TIAGo opens the microwave, drives to table2, grasps the cup (reach,
approach, fingers closed, lift, carry), drives to the microwave, puts the cup inside, closes the door and
switches the microwave on.

Every arm motion drawn is the one feasibility planned and checked (`FeasibilityResult.motions`: the same
grasp, the same trajectories, the same hand postures); nothing is planned a second time here. Each step's
effects are the ones `semantic_twin.tasks.effects.apply_step` computes (what `simulate` applies), written to a
fork of the home with `apply_changes` at the step's end time, so relations are re-derived and the semantic
layer changes then. If the task is infeasible the reason is logged as a TextLog (WARN) and the recording shows
feasibility's plan for picking the cup instead.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr

from kinematics.grasp import GraspPlan
from kinematics.grasp_poses import READY_CONFIGURATION, BasePose, Hold
from kinematics.hand import finger_joints
from kinematics.robot import world_T_base
from kinematics.trajectory import quintic_profile
from semantic_twin.tasks import Planner, Reach, Step
from semantic_twin.tasks.effects import apply_step
from semantic_twin.viz import paths
from semantic_twin.viz.blueprint import twin_blueprint
from semantic_twin.viz.household import is_robot
from semantic_twin.viz.physical import log_contacts, log_grasp_poses, log_planned_path, send_ee_path, send_joint_series
from semantic_twin.viz.robot import RobotView
from semantic_twin.viz.scene import SceneLog
from semantic_twin.viz.semantic import LABEL_LIFT_M, log_questions

APP_ID = "semantic_twin"
GRASP_TARGET = "cup"
TASK = ("heat", GRASP_TARGET)
GRASP_FRAME = "hand_grasping_frame"
DRIVE_SPEED_M_S = 0.4
RATE_HZ = 50.0
STEP_S = 1.0  # a step without an arm motion (or its state change) takes this long
PAUSE_S = 0.25  # between two segments of an arm motion


@dataclass
class DemoSummary:
    """What the recording holds and when (seconds on the `time` timeline)."""

    path: Path
    grasp_ok: bool = False
    grasp_reason: str = ""
    base_pose: tuple[float, float, float] | None = None  # where the grasp was made from
    drive: tuple[float, float] = (0.0, 0.0)  # the first drive
    # (step index, segment name, start, end, samples) of every arm motion segment played
    segments: list[tuple[int, str, float, float, int]] = field(default_factory=list)
    contact_time: float | None = None  # when the fingers closed on the cup
    task: str = ""
    feasible: bool | None = None
    feasibility_reason: str = ""
    plan_steps: list[tuple[float, str]] = field(default_factory=list)  # (time its effects apply, step) per step
    step_spans: list[tuple[float, float, str, dict]] = field(default_factory=list)  # (start, end, text, as_dict)
    plan_skipped: str = ""  # why the requested task is not in the recording ("" when it is)
    result: object = None  # the FeasibilityResult played (its plan and checked motions)
    end_time: float = 0.0
    seconds: float = 0.0


def new_recording(recording_id: str | None = None) -> rr.RecordingStream:
    """A recording stream for the twin (no global recording), on the one `time` timeline (no log_time)."""
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    rec.set_log_time_enabled(False)
    return rec


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")


def _drive(start: BasePose, goal: BasePose, t0: float) -> tuple[np.ndarray, list, np.ndarray]:
    """Times, base poses and base positions of a straight drive, quintic-timed."""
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


class _Player:
    """Plays feasibility's atomic steps and their checked arm motions on the timeline, on a fork of the home.

    The robot is drawn by `RobotView` (arm at `q`, fingers at the segment's hand posture, base at `base`);
    everything else comes from the fork's change notifications through the `SceneLog`. A held object's box
    and label ride in the hand where the grasp put it (`Hold.grasp_T_object`).
    """

    def __init__(self, rec, twin, home: str, view: RobotView, summary: DemoSummary, t0: float) -> None:
        self.rec, self.twin, self.home = rec, twin, home
        self.view, self.robot, self.summary = view, view.robot, summary
        self.q = np.array(READY_CONFIGURATION)
        self.fingers: dict[str, float] = {}
        me = next((o for o in twin.objects(home) if is_robot(o)), None)
        self.robot_id = me.id if me else None
        self.base = BasePose(me.pose.x, me.pose.y, me.pose.yaw) if me else BasePose(0.0, 0.0, 0.0)
        self.t = float(t0)
        self.hold: Hold | None = None  # while the hand holds something

    # --- helpers ------------------------------------------------------------------------------
    def full(self, Q: np.ndarray) -> np.ndarray:
        """Full-model configurations for chain configurations Q, the fingers where the hand has them."""
        out = np.array([self.view.full_configuration(q) for q in np.atleast_2d(Q)])
        model = self.robot.full_model
        for name, value in self.fingers.items():
            out[:, model.joints[model.getJointId(name)].idx_q] = value
        return out

    def _send_held(self, times: np.ndarray, Q: np.ndarray, bases) -> None:
        """The held object's box centre and label along a motion (send_columns, one row per time)."""
        assert self.hold is not None, "only called while the hand holds an object"
        o = self.twin.get(self.home, self.hold.obj.name)
        bases = bases if isinstance(bases, list) else [bases] * len(times)
        centres = np.array([(b * self.robot.fk(q, GRASP_FRAME) * self.hold.grasp_T_object).translation
                            for q, b in zip(np.atleast_2d(Q), bases)], dtype=np.float32)
        index = [paths.time_column(np.asarray(times, dtype=float))]
        self.rec.send_columns(f"{paths.OBJECTS}/{o.id}", indexes=index,
                              columns=rr.Transform3D.columns(translation=centres))
        label = centres + np.array([0.0, 0.0, 0.5 * o.size.z + LABEL_LIFT_M], dtype=np.float32)
        self.rec.send_columns(f"{paths.LABELS}/{o.id}", indexes=index,
                              columns=rr.Points3D.columns(positions=label).partition(np.ones(len(times), dtype=np.int32)))

    def _apply(self, step) -> None:
        """The step's effects (tasks.effects.apply_step, as simulate applies them) written to the fork now."""
        objects = {o.id: o for o in self.twin.objects(self.home)}
        touched = apply_step(self.twin.ontology, objects, step, self.robot_id)
        if touched:
            self.twin.apply_changes(self.home, {oid: objects[oid] for oid in sorted(touched)})
        if self.hold is not None:  # the twin keeps a held object on its robot: draw it in the hand (same cursor)
            o = self.twin.get(self.home, self.hold.obj.name)
            centre = (self.base.world_T_base() * self.robot.fk(self.q, GRASP_FRAME) * self.hold.grasp_T_object).translation
            self.rec.log(f"{paths.OBJECTS}/{o.id}", rr.Transform3D.from_fields(translation=centre))
            self.rec.log(f"{paths.LABELS}/{o.id}",
                         rr.Points3D.from_fields(positions=[centre + np.array([0.0, 0.0, 0.5 * o.size.z + LABEL_LIFT_M])]))

    # --- steps --------------------------------------------------------------------------------
    def play(self, steps: Sequence[Step], motions: dict[int, GraspPlan], label: str) -> None:
        n = len(steps)
        for i, step in enumerate(steps):
            start = self.t
            paths.set_time(self.rec, start)
            self.rec.log(paths.PLAN, rr.TextLog(f"{label}step {i + 1}/{n}: {step}", level=rr.TextLogLevel.INFO))
            if step.action == "move_base":
                self._move_base(step)
            elif i in motions:
                self._motion(i, motions[i])
            else:
                self.t += STEP_S
            paths.set_time(self.rec, self.t)
            self._apply(step)
            self.summary.plan_steps.append((self.t, str(step)))
            self.summary.step_spans.append((start, self.t, str(step), step.as_dict()))

    def _move_base(self, step) -> None:
        goal = BasePose(float(step.args["x"]), float(step.args["y"]), float(step.args["yaw"]))
        times, bases, base_xyz = _drive(self.base, goal, self.t)
        paths.set_time(self.rec, self.t)
        log_planned_path(self.rec, "drive", base_xyz)
        Q = np.repeat(self.q[None], len(times), axis=0)
        self.view.send_motion(self.rec, times, self.full(Q), bases)
        if self.hold is not None:
            self._send_held(times, Q, bases)
        if self.summary.drive == (0.0, 0.0):
            self.summary.drive = (self.t, float(times[-1]))
        self.base = goal
        self.t = float(times[-1])

    def _motion(self, i: int, plan: GraspPlan) -> None:
        """Every checked segment of the step's arm motion, at the base it was planned from."""
        s = self.summary
        w_T_b = plan.base_pose.world_T_base()
        if plan.kind == "grasp":
            s.grasp_ok, s.grasp_reason = plan.ok, plan.reason
            s.base_pose = (plan.base_pose.x, plan.base_pose.y, plan.base_pose.yaw)
        paths.set_time(self.rec, self.t)
        if plan.world_T_approach is not None and plan.world_T_grasp is not None:
            log_grasp_poses(self.rec, plan.world_T_approach, plan.world_T_grasp)
        for seg in plan.segments:
            self.fingers = finger_joints(self.robot, seg.hand)
            if seg.held is None and self.hold is not None:  # the hand opened at the place
                self.hold = None
            if seg.held is not None and self.hold is None and plan.hold is not None:
                self.hold = plan.hold  # the fingers closed on the object at the end of the approach
                s.contact_time = self.t
            traj = seg.trajectory
            self.t += PAUSE_S
            times = self.t + traj.times
            q_full = self.full(traj.positions)
            hand = self.view.frame_positions(q_full, w_T_b, GRASP_FRAME)
            paths.set_time(self.rec, self.t)
            log_planned_path(self.rec, f"{i}_{_slug(seg.name)}", hand)
            self.view.send_motion(self.rec, times, q_full, w_T_b)
            send_ee_path(self.rec, times, hand)
            send_joint_series(self.rec, times, traj.joint_names, traj.positions)
            if self.hold is not None:
                self._send_held(times, traj.positions, w_T_b)
            if seg.collision.in_collision:  # never for a feasible plan; shown if one ever is
                k = min(seg.collision.sample or 0, len(traj) - 1)
                paths.set_time(self.rec, float(times[k]))
                lt, _ = self.view.link_poses(q_full[k], w_T_b)
                log_contacts(self.rec, seg.collision.contacts, dict(zip(self.view.links, lt)))
            s.segments.append((i, seg.name, self.t, float(times[-1]), len(traj)))
            self.t = float(times[-1])
            self.q = np.asarray(traj.goal, dtype=float)
        if plan.kind == "grasp" and plan.hold is not None:
            self.hold = plan.hold


def record_demo(world, home: str, out: Path | str, *, reach: Reach | None = None, answers: Sequence | None = None,
                task: tuple[str, str] | None = TASK, feasibility=None,
                rec: rr.RecordingStream | None = None) -> DemoSummary:
    """Write the demo recording to `out` (.rrd). `world` is not changed (the timeline plays on a fork).

    task: (action, object) asked of task feasibility (default heat cup; None: pick the cup).
    feasibility: a precomputed `FeasibilityResult` for it (default: planned here on the fork with `reach`).
    answers: the planning answers (default: report.planning_answers).
    """
    from semantic_twin.app.report import planning_answers

    started = time.perf_counter()
    out = Path(out)
    summary = DemoSummary(out)
    planner = Planner(world, reach=reach)
    view = RobotView(planner.reach.robot)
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

    # the task plan (on the home as it is at t = 0) or, if there is none, feasibility's plan to pick the cup
    result = None
    if task is not None:
        summary.task = f"{task[0]}({task[1]})"
        result = feasibility if feasibility is not None else planner.feasibility(home, *task)
        summary.feasible, summary.feasibility_reason = result.feasible, result.reason
        if not result.feasible:
            summary.plan_skipped = f"{summary.task} is infeasible: {result.reason}"
    else:
        summary.plan_skipped = "no task requested"
    label = f"{summary.task} "
    if result is None or not result.feasible:
        result = planner.feasibility(home, "pick", GRASP_TARGET)
        label = "cup grasp "
        if not result.feasible:
            summary.grasp_reason = result.reason

    summary.result = result
    player = _Player(rec, twin, home, view, summary, 0.5)
    view.log_pose(rec, player.full(player.q)[0], player.base.world_T_base())
    listener = lambda _home, changes: scene.apply(rec, changes)  # noqa: E731
    twin.add_listener(listener)
    if summary.plan_skipped:
        rec.log(paths.PLAN, rr.TextLog(summary.plan_skipped, level=rr.TextLogLevel.WARN))
    if result.feasible:
        player.play(result.plan, result.motions, label)
    else:
        paths.set_time(rec, player.t)
        rec.log(paths.PLAN, rr.TextLog(f"cup grasp: {result.reason}", level=rr.TextLogLevel.WARN))
    summary.end_time = player.t
    twin.remove_listener(listener)
    twin.close()
    rec.flush()
    rec.disconnect()
    summary.seconds = time.perf_counter() - started
    return summary


__all__ = ["DemoSummary", "new_recording", "record_demo"]
