"""Executing a feasible task on the robot: each plan step becomes commands (move_base, the quintic arm
trajectory to the pose the planner's IK found, the gripper); a step's effects are committed to the twin
when the robot's reported state shows its commands done. A failed, timed-out or cancelled command fails
the job with its reason; the steps done so far stay committed, so the twin matches what the robot did."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .commands import TERMINAL, Command, CommandQueue
from .errors import TwinError, UnknownCommandError
from .execution_report import consistency
from .tasks import FeasibilityResult, Step, TaskRequest
from .tasks.effects import apply_step
from .world import World

if TYPE_CHECKING:
    from .tasks import Planner

ARM_KNOT_STRIDE = 5  # every 5th 100 Hz sample of the quintic is a trajectory point (20 Hz knots)
JOB_STATUSES = ("running", "done", "failed", "cancelled")


class TaskRefusedError(TwinError):
    """An infeasible task: it is not executed (the reason is the feasibility answer's)."""

    def __init__(self, result: FeasibilityResult) -> None:
        super().__init__(f"infeasible: {result.reason}")
        self.result = result


class JobBusyError(TwinError):
    """The robot already runs a job."""


@dataclass
class JobStep:
    """A plan step and its execution: the command bodies to send, their ids, status, reason."""

    step: Step
    q_target: list[float] | None
    status: str = "pending"  # pending → running → done | failed | cancelled
    reason: str = ""
    commands: list[str] = field(default_factory=list)
    bodies: list[dict[str, Any]] = field(default_factory=list)
    committed: list[str] = field(default_factory=list)

    def as_dict(self, queue: CommandQueue, home: str, robot: str) -> dict[str, Any]:
        return {**self.step.as_dict(), "status": self.status, "reason": self.reason,
                "commands": [queue.get(home, robot, c).as_dict() for c in self.commands],
                "committed": self.committed}


@dataclass
class Job:
    """One task's execution on one robot."""

    id: str
    home: str
    robot: str
    request: TaskRequest
    result: FeasibilityResult
    steps: list[JobStep]
    created: float
    status: str = "running"
    reason: str = ""
    finished_at: float | None = None
    current: int = 0


def _targets(result: FeasibilityResult) -> list[list[float] | None]:
    """Per plan step, the arm configuration the planner's IK found for it (None for move_base and for steps
    the planner checked no reach for): the passed reach checks, matched to the steps by subject, in order."""
    reach = [c for c in result.checks if c.kind == "kinematic" and c.passed and "q_grasp" in c.data
             and "@" not in c.name]
    out: list[list[float] | None] = []
    i = 0
    for s in result.plan:
        if s.action == "move_base":
            out.append(None)
            continue
        j = next((k for k in range(i, len(reach)) if reach[k].subject == s.object), None)
        out.append(list(reach[j].data["q_grasp"]) if j is not None else None)
        if j is not None:
            i = j + 1
    return out


class JobRunner:
    """Jobs over one World and one CommandQueue; the queue's status changes drive them."""

    def __init__(self, world: World, queue: CommandQueue, planner: Planner | None = None, *,
                 clock: Callable[[], float] = time.time,
                 before_start: Callable[[str, str], None] | None = None) -> None:
        self.world, self.queue, self._planner = world, queue, planner
        self.plan_lock = threading.Lock()
        self.clock = clock
        self.before_start = before_start  # (home, robot): get the robot's current state into the queue
        self._jobs: dict[str, Job] = {}
        self._by_command: dict[str, str] = {}
        self._ids = itertools.count(1)
        self._lock = threading.RLock()
        queue.on_change(self._on_command)

    @property
    def planner(self) -> Planner:
        """The planner (by default on its own TIAGo model: kinematics scratch data is not shared across threads)."""
        if self._planner is None:
            from kinematics.robot import TiagoModel

            from .tasks import Planner, Reach

            self._planner = Planner(self.world, reach=Reach(TiagoModel()))
        return self._planner

    # --- API ---------------------------------------------------------------------------------------
    def execute(self, home: str, request: TaskRequest, *, allow_base_motion: bool = True) -> Job:
        """Plan the task; refuse it if infeasible, else start executing it on the plan's robot."""
        with self.plan_lock:
            result = self.planner.evaluate(home, request, allow_base_motion=allow_base_motion)
        if not result.feasible:
            raise TaskRefusedError(result)
        if result.robot is None:
            raise TaskRefusedError(result)
        steps = [JobStep(s, q) for s, q in zip(result.plan, _targets(result))]
        with self._lock:
            busy = [j for j in self._jobs.values() if j.home == home and j.robot == result.robot and j.status == "running"]
            if busy:
                raise JobBusyError(f"robot {result.robot!r} is running job {busy[0].id}; cancel it or wait")
            job = Job(f"j{next(self._ids)}", home, result.robot, request, result, steps, self.clock())
            self._jobs[job.id] = job
        if self.before_start is not None:
            self.before_start(home, job.robot)  # the first trajectory starts where the arm is
        self._advance(job)
        return job

    def get(self, jid: str) -> Job:
        with self._lock:
            job = self._jobs.get(jid)
        if job is None:
            raise UnknownCommandError(f"no job {jid!r}")
        return job

    def cancel(self, jid: str) -> Job:
        """Stop a running job: its unfinished commands are cancelled; committed steps stay."""
        job = self.get(jid)
        with self._lock:
            if job.status == "running":
                self._end(job, "cancelled", "cancelled by request")
        return job

    def as_dict(self, job: Job) -> dict[str, Any]:
        return {"id": job.id, "home": job.home, "robot": job.robot, "task": job.result.as_dict()["action"],
                "object": job.request.object, "status": job.status, "reason": job.reason, "created": job.created,
                "finished_at": job.finished_at, "plan_reason": job.result.reason,
                "steps": [s.as_dict(self.queue, job.home, job.robot) for s in job.steps]}

    def consistency(self, jid: str) -> dict[str, Any]:
        """The job's virtual–real consistency report."""
        job = self.get(jid)
        commands = [self.queue.get(job.home, job.robot, c) for s in job.steps for c in s.commands]
        samples = self.queue.samples(job.home, job.robot, job.created, job.finished_at)
        return {"job": job.id, "status": job.status, **consistency(commands, samples)}

    # --- the machinery -----------------------------------------------------------------------------
    def _on_command(self, c: Command) -> None:
        with self._lock:
            jid = self._by_command.get(c.id)
            job = self._jobs.get(jid) if jid else None
            if job is None or job.status != "running" or c.status not in TERMINAL:
                return
            step = job.steps[job.current]
            if c.status != "done":
                step.status, step.reason = "failed", f"command {c.id} ({c.kind}) {c.status}: {c.reason}"
                self._end(job, "failed", f"step {job.current + 1} ({step.step}) failed: {step.reason}")
                return
        self._advance(job)

    def _advance(self, job: Job) -> None:
        """Send the current step's next command, or commit the step and start the next one."""
        with self._lock:
            while job.status == "running":
                if job.current >= len(job.steps):
                    self._end(job, "done", f"all {len(job.steps)} steps done")
                    return
                step = job.steps[job.current]
                if step.status == "pending":
                    step.status = "running"
                    step.bodies = self._bodies(job, step)
                if len(step.commands) < len(step.bodies):
                    body = step.bodies[len(step.commands)]
                    c = self.queue.submit(job.home, job.robot, body, job=job.id)
                    step.commands.append(c.id)
                    self._by_command[c.id] = job.id
                    return
                last = self.queue.get(job.home, job.robot, step.commands[-1]) if step.commands else None
                if last is not None and last.status != "done":
                    return
                self._commit(job, step)
                job.current += 1

    def _bodies(self, job: Job, step: JobStep) -> list[dict[str, Any]]:
        s = step.step
        if s.action == "move_base":
            return [{"kind": "move_base", "goal": {k: float(s.args[k]) for k in ("x", "y", "yaw")}}]
        out: list[dict[str, Any]] = []
        if step.q_target is not None:
            out.append({"kind": "arm_trajectory", "trajectory": self._arm_trajectory(job, step.q_target)})
        if s.action == "pick":
            out.append({"kind": "gripper", "close": True})
        elif s.action == "place":
            out.append({"kind": "gripper", "close": False})
        return out

    def _arm_trajectory(self, job: Job, q_goal: list[float]) -> dict[str, Any]:
        """The quintic from the robot's reported arm configuration to q_goal (URDF velocity limits)."""
        from kinematics.trajectory import quintic_trajectory

        robot = self.planner.reach.robot
        last = self.queue.last_state(job.home, job.robot)
        names = list(robot.joint_names)
        q0 = np.array([last.joints.get(n, m) if last else m for n, m in zip(names, robot.limits.mid)])
        traj = quintic_trajectory(robot, robot.limits.clip(q0), robot.limits.clip(np.array(q_goal)))
        idx = list(range(ARM_KNOT_STRIDE, len(traj.times), ARM_KNOT_STRIDE))
        if not idx or idx[-1] != len(traj.times) - 1:
            idx.append(len(traj.times) - 1)
        return {"joint_names": names,
                "points": [{"positions": [round(float(v), 6) for v in traj.positions[i]],
                            "time_from_start": round(float(traj.times[i]), 4)} for i in idx if traj.times[i] > 0]}

    def _commit(self, job: Job, step: JobStep) -> None:
        """Apply the step's effects to the live twin (one transaction)."""
        objects = {o.id: o for o in self.world.objects(job.home)}
        changed = apply_step(self.world.ontology, objects, step.step, job.robot)
        if changed:
            self.world.apply_changes(job.home, {oid: objects[oid] for oid in sorted(changed)}, source="task")
        step.status, step.committed = "done", sorted(changed)
        step.reason = "robot reported every command done; effects committed"

    def _end(self, job: Job, status: str, reason: str) -> None:
        job.status, job.reason, job.finished_at = status, reason, self.clock()
        for s in job.steps:
            for cid in s.commands:
                self.queue.cancel(cid, f"job {job.id} {status}")
            if s.status in ("pending", "running"):
                s.status = "cancelled" if s.status == "pending" or status == "cancelled" else "failed"
                s.reason = s.reason or f"job {status}"
