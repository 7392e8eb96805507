"""Commands out to a home's robot and task execution: `POST/GET /homes/{home}/robots/{id}/commands…`,
the bridge's `…/commands/claim` and `…/commands/{cid}/report`, `POST /tasks/execute`, `GET/DELETE
/tasks/jobs/{id}` and `GET /tasks/jobs/{id}/consistency`.

A feed thread reads the robots' states from the twin 100 times a second while commands run (it ends when
none does) and hands them to the queue, which judges `done`, `timed_out` and a silent robot.
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

from fastapi import APIRouter, Body, Depends, Path, Query, Request
from fastapi.responses import Response

from semantic_twin.commands import CommandQueue, Sample
from semantic_twin.errors import InvalidCommandError
from semantic_twin.objects import ID_PATTERN
from semantic_twin.jobs import JobBusyError, JobRunner, TaskRefusedError
from semantic_twin.world import World

from .auth import Auth
from .errors import error_response, error_responses
from .limits import json_body
from .objects import json_response
from .robot_models import ClaimOut, CommandOut, CommandsOut, ConsistencyOut, JobOut
from .tasks import TaskIn

if TYPE_CHECKING:
    from semantic_twin.tasks import Planner

FEED_PERIOD_S = 0.01


class StateFeed:
    """Polls the twin's robot states for the robots with running commands and feeds them to the queue."""

    def __init__(self, world: World, queue: CommandQueue) -> None:
        self.world, self.queue = world, queue
        self._thread: threading.Thread | None = None
        self._seen: dict[tuple[str, str], float] = {}
        self._lock = threading.Lock()

    def ensure_running(self) -> None:
        """Start the feed thread unless it runs."""
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="robot-state-feed", daemon=True)
                self._thread.start()

    def _run(self) -> None:
        while True:
            time.sleep(FEED_PERIOD_S)
            with self._lock:
                robots = {(c.home, c.robot) for c in self.queue.running()}
                if not robots:
                    self._thread = None
                    return
            for home, robot in robots:
                self.poll(home, robot)
            self.queue.tick()

    def poll(self, home: str, robot: str) -> None:
        """Hand the robot's current state to the queue if it is new."""
        try:
            s = self.world.robot_state(home, robot)
        except Exception:  # noqa: BLE001 - a store hiccup: the queue's staleness check covers a lasting one
            return
        if self._seen.get((home, robot)) == s.time:
            return
        self._seen[(home, robot)] = s.time
        self.queue.observe(home, robot, Sample(s.time, time.time(), dict(s.joints), (s.base.x, s.base.y, s.base.yaw)))


def robot_commands_router(world: World, auth: Auth, *, planner: Planner | None = None,
                          default_home: str = "paper_lab") -> APIRouter:
    """The command and job endpoints over `world`, checked by `auth` (one queue and one job runner per router)."""
    queue = CommandQueue()
    feed = StateFeed(world, queue)
    runner = JobRunner(world, queue, planner, before_start=feed.poll)
    router = APIRouter(tags=["robot commands"])
    reads = error_responses(401, 403, 404, 422, 429, 503)  # 422: a path id that breaks its pattern
    posts = error_responses(400, 401, 403, 404, 413, 415, 422, 429, 503)
    jobs: dict[str, str] = {}  # job id → home, for the auth check on a job
    home_p = Path(..., pattern=ID_PATTERN, description="id of the home")
    robot_p = Path(..., pattern=ID_PATTERN, description="id of the robot (a Robot-class object of the home)")
    cid_p = Path(..., pattern=r"^c[0-9]{1,18}$", description="command id, as submit answered it (c1, c2, …)")
    jid_p = Path(..., pattern=r"^j[0-9]{1,18}$", description="job id, as /tasks/execute answered it (j1, j2, …)")

    def robot_exists(home: str, rid: str) -> None:
        if not world.ontology.is_a(world.get(home, rid).cls, "Robot"):  # get raises for an unknown home or object
            raise InvalidCommandError(f"{rid!r} in home {home!r} is not a robot")

    @router.post("/homes/{home}/robots/{rid}/commands", status_code=201, dependencies=[Depends(json_body)],
                 responses=posts, response_model=CommandOut, response_description="the queued command")
    def submit(request: Request,
               body: Any = Body(..., examples=[{"kind": "move_base", "goal": {"x": 1.0, "y": 0.5, "yaw": 0.0}}]),
               home: str = home_p, rid: str = robot_p) -> Response:
        """Queue a command: arm/torso/head_trajectory {trajectory: {joint_names, points: [{positions,
        time_from_start}]}}, move_base {goal: {x, y, yaw}} (map = home frame), gripper {close}; optional
        timeout_s and tolerance."""
        auth.require(request, "write", home)
        robot_exists(home, rid)
        c = queue.submit(home, rid, body)
        feed.ensure_running()
        return json_response(c.as_dict(), 201)

    @router.get("/homes/{home}/robots/{rid}/commands", responses=reads, response_model=CommandsOut,
                response_description="the robot's commands, oldest first")
    def list_commands(request: Request, home: str = home_p, rid: str = robot_p,
                      status: str | None = Query(None, max_length=16, description="only commands with this status: queued, "
                                                                             "sent, done, failed, timed_out or cancelled")
                      ) -> Response:
        """The robot's commands, oldest first (optionally of one status)."""
        auth.require(request, "read", home)
        return json_response({"commands": [c.as_dict() for c in queue.of_robot(home, rid, status)]})

    @router.get("/homes/{home}/robots/{rid}/commands/{cid}", responses=reads, response_model=CommandOut,
                response_description="the command and its status")
    def get_command(request: Request, home: str = home_p, rid: str = robot_p, cid: str = cid_p) -> Response:
        """A command's status: queued → sent → done | failed | timed_out (| cancelled), with the reason."""
        auth.require(request, "read", home)
        return json_response(queue.get(home, rid, cid).as_dict())

    @router.post("/homes/{home}/robots/{rid}/commands/claim", responses=reads, response_model=ClaimOut,
                 response_description="the commands handed to the bridge and the running ones")
    def claim(request: Request, home: str = home_p, rid: str = robot_p,
              wait_s: float = Query(0.0, ge=0.0, le=5.0, description="wait up to this long (s) for a command")) -> Response:
        """For the robot's bridge: the queued commands, now `sent`, and the ids of all running ones."""
        auth.require(request, "write", home)
        robot_exists(home, rid)
        feed.ensure_running()
        sent, active = queue.claim(home, rid, wait_s)
        return json_response({"commands": [c.as_dict() for c in sent], "active": active})

    @router.post("/homes/{home}/robots/{rid}/commands/{cid}/report", dependencies=[Depends(json_body)],
                 responses=posts, response_model=CommandOut, response_description="the command, now failed")
    def report(request: Request, body: dict[str, Any] = Body(..., examples=[
                   {"status": "failed", "reason": "the arm controller rejected the trajectory"}]), home: str = home_p, rid: str = robot_p,
               cid: str = cid_p) -> Response:
        """For the bridge: `{"status": "failed", "reason"}` when a command could not run on the robot."""
        auth.require(request, "write", home)
        reason = body.get("reason")
        c = queue.report(home, rid, cid, body.get("status"), reason if isinstance(reason, str) else "no reason given")
        return json_response(c.as_dict())

    @router.post("/tasks/execute", status_code=202, dependencies=[Depends(json_body)], response_model=JobOut,
                 responses={**posts, 409: {**error_responses(409)[409], "description": "refused: the task is infeasible "
                                            "(TaskRefused, with `feasibility`) or the robot runs a job (JobBusy)"}},
                 response_description="the job, started")
    def execute(body: TaskIn, request: Request) -> Response:
        """Execute a feasible task on the robot (same body as /tasks/feasibility); an infeasible one is refused
        (409) with the feasibility reason."""
        home = body.home or default_home
        auth.require(request, "write", home)
        try:
            job = runner.execute(home, body.request(), allow_base_motion=body.allow_base_motion)
        except TaskRefusedError as exc:
            return error_response(409, "TaskRefused", exc.result.reason, feasibility=exc.result.as_dict())
        except JobBusyError as exc:
            return error_response(409, "JobBusy", str(exc))
        jobs[job.id] = home
        feed.ensure_running()
        return json_response(runner.as_dict(job), 202)

    def job_of(request: Request, jid: str, right: str) -> str:
        auth.require(request, right, jobs.get(jid))
        return jid

    @router.get("/tasks/jobs/{jid}", responses=reads, response_model=JobOut, response_description="the job")
    def get_job(request: Request, jid: str = jid_p) -> Response:
        """The job's steps, each with its commands and status, and what each committed to the twin."""
        return json_response(runner.as_dict(runner.get(job_of(request, jid, "read"))))

    @router.delete("/tasks/jobs/{jid}", responses=reads, response_model=JobOut,
                   response_description="the job, cancelled unless it had ended")
    def cancel_job(request: Request, jid: str = jid_p) -> Response:
        """Cancel a running job (committed steps stay)."""
        return json_response(runner.as_dict(runner.cancel(job_of(request, jid, "write"))))

    @router.get("/tasks/jobs/{jid}/consistency", responses=reads, response_model=ConsistencyOut,
                response_description="the job's consistency report")
    def job_consistency(request: Request, jid: str = jid_p) -> Response:
        """Commanded vs reported joints (RMS, max, lag), base goal vs final pose, twin vs robot latency."""
        return json_response(runner.consistency(job_of(request, jid, "read")))

    return router
