"""Execute a task on the in-process simulated TIAGo, in simulated time: the twin's job runner and command
queue against a SimRobot, stepped at 100 Hz with no wall-clock waiting (the demo's robot, and tests')."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from semantic_twin.commands import CommandQueue, Sample
from semantic_twin.jobs import Job, JobRunner
from semantic_twin.tasks import TaskRequest
from semantic_twin.world import World

from .inprocess import SimRobot
from .sim import RATE_HZ, Pose2D, SimTiago
from .tiago import tiago_urdf, urdf_limits


class SimClock:
    """The simulated robot's clock, shared by the queue and the job runner."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = start

    def __call__(self) -> float:
        return self.t


@dataclass
class Execution:
    """An executed job, its runner (for the report) and the states the twin was given."""

    job: Job
    runner: JobRunner
    states: list[dict[str, Any]]


def sim_robot_at(world: World, home: str, robot: str, **kw: Any) -> SimRobot:
    """A SimRobot standing where the twin has the robot."""
    p = world.get(home, robot).pose
    return SimRobot(SimTiago.at(urdf_limits(tiago_urdf()), Pose2D(p.x, p.y, p.yaw), **kw))


def execute(world: World, home: str, request: TaskRequest, *, robot_id: str = "tiago", robot: SimRobot | None = None,
            on_state: Callable[[dict[str, Any]], None] | None = None, max_s: float = 600.0,
            start_time: float = 0.0) -> Execution:
    """Plan and run `request` on a simulated TIAGo (the home's `robot_id`) until the job ends (or max_s of robot time)."""
    clock = SimClock(start_time)
    queue = CommandQueue(clock=clock)
    runner = JobRunner(world, queue, clock=clock)
    robot = robot or sim_robot_at(world, home, robot_id)
    states: list[dict[str, Any]] = []
    dt = 1.0 / RATE_HZ

    def tick() -> None:
        state = robot.step(dt)
        clock.t += dt
        if state is None:
            return
        state = {"time": clock.t, **state}
        states.append(state)
        if on_state is not None:
            on_state(state)
        b = state["base"]
        queue.observe(home, robot_id, Sample(clock.t, clock.t, state["joints"], (b["x"], b["y"], b["yaw"])))
    while not states:  # the twin knows where the robot is before the job plans its first trajectory
        tick()
    job = runner.execute(home, request)
    for _ in range(int(max_s * RATE_HZ)):
        for c in queue.claim(home, robot_id)[0]:
            robot.apply(c.as_dict())
        tick()
        queue.tick()
        if job.status != "running":
            break
    else:
        runner.cancel(job.id)
    return Execution(job, runner, states)


def execution_report(ex: Execution) -> str:
    """The executed job as text: each step with its commands and what it committed, then the consistency."""
    from semantic_twin.app.report import table

    job = ex.runner.as_dict(ex.job)
    rows = [(str(i), s["action"] + (f" {s['object']}" if s.get("object") else ""), s["status"],
             ", ".join(f"{c['kind']} {c['status']}" for c in s["commands"]) or "-", ", ".join(s["committed"]) or "-")
            for i, s in enumerate(job["steps"], 1)]
    r = ex.runner.consistency(ex.job.id)
    worst = max((e["max"] for t in r["trajectories"] for e in t["joints"].values()), default=0.0)
    lag = max((t["lag_s"] for t in r["trajectories"]), default=0.0)
    base = max((b["position_error_m"] for b in r["base"]), default=0.0)
    span = ex.states[-1]["time"] - ex.states[0]["time"] if ex.states else 0.0
    return "\n".join([
        f"Executed {job['task']}({job['object']}) on the simulated TIAGo: {job['status']} ({job['reason']}), "
        f"{span:.1f} s of robot time, {len(ex.states)} states to the twin",
        table(["#", "step", "status", "commands", "committed to the twin"], rows),
        f"consistency: {'within' if r['within_tolerance'] else 'OUTSIDE'} tolerance; worst joint error "
        f"{worst * 1000:.1f} mrad, lag {lag * 1000:.0f} ms, base goal error {base * 1000:.1f} mm"
        + (f"; violations: {'; '.join(r['violations'])}" if r["violations"] else "")])
