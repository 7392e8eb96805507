"""Commands out to a home's robot and task execution: `POST/GET /homes/{home}/robots/{id}/commands…`,
the bridge's `…/commands/claim` and `…/commands/{cid}/report`, `POST /tasks/execute`, `GET/DELETE
/tasks/jobs/{id}` and `GET /tasks/jobs/{id}/consistency`.

A feed thread (started with the first command) reads the robot's state from the twin 100 times a second
while commands run and hands it to the queue, which judges `done`, `timed_out` and a silent robot.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import APIRouter, Body, Depends, Path, Query
from fastapi.responses import JSONResponse, Response

from semantic_twin.commands import CommandQueue, Sample
from semantic_twin.errors import InvalidCommandError
from semantic_twin.jobs import JobBusyError, JobRunner, TaskRefusedError
from semantic_twin.tasks import Planner
from semantic_twin.world import World

from .errors import error_body
from .tasks import TaskIn, _json

_ID = r"^[A-Za-z][A-Za-z0-9_\-]{0,127}$"
FEED_PERIOD_S = 0.01

Check = Callable[..., Awaitable[None]]


class StateFeed:
    """Polls the twin's robot states for the robots with running commands and feeds them to the queue."""

    def __init__(self, world: World, queue: CommandQueue) -> None:
        self.world, self.queue = world, queue
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._seen: dict[tuple[str, str], float] = {}
        self._lock = threading.Lock()

    def ensure_running(self) -> None:
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="robot-state-feed", daemon=True)
                self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        while not self._stop.wait(FEED_PERIOD_S):
            robots = {(c.home, c.robot) for c in self.queue.running()}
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


def robot_commands_router(world: World, *, read: Check, write: Check, planner: Planner | None = None,
                          default_home: str = "paper_lab") -> APIRouter:
    """The command and job endpoints over `world` (one queue and one job runner per router)."""
    queue = CommandQueue()
    feed = StateFeed(world, queue)
    runner = JobRunner(world, queue, planner, before_start=feed.poll)
    router = APIRouter(tags=["robot commands"], on_shutdown=[feed.stop])
    home_p = Path(..., pattern=_ID, description="home id")
    robot_p = Path(..., pattern=_ID, description="robot id")
    cid_p = Path(..., pattern=r"^c[0-9]{1,18}$", description="command id")
    jid_p = Path(..., pattern=r"^j[0-9]{1,18}$", description="job id")

    def robot_exists(home: str, rid: str) -> None:
        if not world.ontology.is_a(world.get(home, rid).cls, "Robot"):  # get raises for an unknown home or object
            raise InvalidCommandError(f"{rid!r} in home {home!r} is not a robot")

    @router.post("/homes/{home}/robots/{rid}/commands", status_code=201, dependencies=[Depends(write)])
    def submit(body: Any = Body(..., examples=[{"kind": "move_base", "goal": {"x": 1.0, "y": 0.5, "yaw": 0.0}}]),
               home: str = home_p, rid: str = robot_p) -> Response:
        """Queue a command: arm/torso/head_trajectory {trajectory: {joint_names, points: [{positions,
        time_from_start}]}}, move_base {goal: {x, y, yaw}} (map = home frame), gripper {close}; optional
        timeout_s and tolerance."""
        robot_exists(home, rid)
        c = queue.submit(home, rid, body)
        feed.ensure_running()
        return _json(c.as_dict(), 201)

    @router.get("/homes/{home}/robots/{rid}/commands", dependencies=[Depends(read)])
    def list_commands(home: str = home_p, rid: str = robot_p,
                      status: str | None = Query(None, max_length=16)) -> Response:
        """The robot's commands, oldest first (optionally of one status)."""
        return _json({"commands": [c.as_dict() for c in queue.list(home, rid, status)]})

    @router.get("/homes/{home}/robots/{rid}/commands/{cid}", dependencies=[Depends(read)])
    def get_command(home: str = home_p, rid: str = robot_p, cid: str = cid_p) -> Response:
        """A command's status: queued → sent → done | failed | timed_out (| cancelled), with the reason."""
        return _json(queue.get(home, rid, cid).as_dict())

    @router.post("/homes/{home}/robots/{rid}/commands/claim", dependencies=[Depends(write)])
    def claim(home: str = home_p, rid: str = robot_p,
              wait_s: float = Query(0.0, ge=0.0, le=5.0, description="wait up to this long (s) for a command")) -> Response:
        """For the robot's bridge: the queued commands, now `sent`, and the ids of all running ones."""
        robot_exists(home, rid)
        feed.ensure_running()
        sent, active = queue.claim(home, rid, wait_s)
        return _json({"commands": [c.as_dict() for c in sent], "active": active})

    @router.post("/homes/{home}/robots/{rid}/commands/{cid}/report", dependencies=[Depends(write)])
    def report(body: dict[str, Any] = Body(...), home: str = home_p, rid: str = robot_p, cid: str = cid_p) -> Response:
        """For the bridge: `{"status": "failed", "reason"}` when a command could not run on the robot."""
        reason = body.get("reason")
        c = queue.report(home, rid, cid, body.get("status"), reason if isinstance(reason, str) else "no reason given")
        return _json(c.as_dict())

    @router.post("/tasks/execute", status_code=202, dependencies=[Depends(write)])
    def execute(body: TaskIn) -> Response:
        """Execute a feasible task on the robot (same body as /tasks/feasibility); an infeasible one is refused
        (409) with the feasibility reason."""
        try:
            job = runner.execute(body.home or default_home, body.request(), allow_base_motion=body.allow_base_motion)
        except TaskRefusedError as exc:
            return JSONResponse({**error_body("TaskRefused", exc.result.reason), "feasibility": exc.result.as_dict()},
                                status_code=409)
        except JobBusyError as exc:
            return JSONResponse(error_body("JobBusy", str(exc)), status_code=409)
        feed.ensure_running()
        return _json(runner.as_dict(job), 202)

    @router.get("/tasks/jobs/{jid}", dependencies=[Depends(read)])
    def get_job(jid: str = jid_p) -> Response:
        """The job's steps, each with its commands and status, and what each committed to the twin."""
        return _json(runner.as_dict(runner.get(jid)))

    @router.delete("/tasks/jobs/{jid}", dependencies=[Depends(write)])
    def cancel_job(jid: str = jid_p) -> Response:
        """Cancel a running job (committed steps stay)."""
        return _json(runner.as_dict(runner.cancel(jid)))

    @router.get("/tasks/jobs/{jid}/consistency", dependencies=[Depends(read)])
    def job_consistency(jid: str = jid_p) -> Response:
        """Commanded vs reported joints (RMS, max, lag), base goal vs final pose, twin vs robot latency."""
        return _json(runner.consistency(jid))

    return router
