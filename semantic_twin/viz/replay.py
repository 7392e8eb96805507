"""A home's recorded history as a Rerun recording on the wall-clock timeline: objects, the robot, the events.

The three layers are logged by the same code as the live view (`scene.SceneLog` for objects,
`robot.RobotView` for TIAGo posed by FK); joint positions go to `/physical/joints/<joint>` and
each event to `/semantic/events` as a text log.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import rerun as rr

from ..errors import InvalidTimeError
from ..events import Event
from . import paths
from .household import is_robot
from .scene import SceneLog

WALL_CLOCK = "wall_clock"
EVENTS_ENTITY = f"{paths.SEMANTIC}/events"
APP_ID = "semantic_twin_replay"


@dataclass(frozen=True)
class ReplaySummary:
    """What a replay wrote."""

    events: int
    robot_samples: int
    start: float
    end: float


def describe(event: Event) -> str:
    """One line for the text log: seq, source, what changed."""
    parts = []
    for oid, o in sorted(event.objects.items()):
        parts.append(f"{oid} removed" if o is None else f"{oid} at ({o.pose.x:.2f}, {o.pose.y:.2f}, {o.pose.z:.2f})")
    for rid, r in sorted(event.robots.items()):
        parts.append(f"{rid} holds {r.held}" if r.held else f"{rid} moves")
    return f"#{event.seq} {event.source}: " + ("; ".join(parts) or "no change")


def replay(world, home: str, out: Path, *, start: float | None = None, end: float | None = None) -> ReplaySummary:
    """Write `home`'s history between `start` and `end` (epoch s; default: all of it) to the .rrd file `out`."""
    from kinematics.robot import TiagoModel

    from ..robot_body import RobotBody
    from .robot import RobotView

    events = world.events(home)
    if not events:
        raise InvalidTimeError(f"home {home!r} has no recorded events")
    t0 = events[0].time if start is None else start
    t1 = events[-1].time if end is None else end
    past = world.at(home, t0)
    rec = rr.RecordingStream(APP_ID)
    rec.save(str(out))
    rec.set_log_time_enabled(False)
    tiago = TiagoModel()
    view, body = RobotView(tiago), RobotBody(tiago)

    def at(t: float) -> None:
        rec.set_time(WALL_CLOCK, timestamp=t)
        paths.set_time(rec, t - t0)

    def pose_robot(state) -> None:
        view.log_pose(rec, body.configuration(state.joints), state.base.world_T_base())
        for name, value in sorted(state.joints.items()):
            rec.log(f"{paths.PHYSICAL}/joints/{name}", rr.Scalars(value))

    at(t0)
    objects = past.objects(home)
    scene = SceneLog(objects, past.home_label(home))
    view.log_geometry(rec, collision=False)
    scene.log_all(rec)
    samples = 0
    for robot in (o for o in objects if is_robot(o)):
        state = past.robot_state(home, robot.id)
        if state is not None:
            pose_robot(state)
            samples += 1
    n = 0
    for e in events:
        if not t0 < e.time <= t1:
            continue
        at(e.time)
        scene.apply(rec, e.objects)
        for state in e.robots.values():
            pose_robot(state)
            samples += 1
        rec.log(EVENTS_ENTITY, rr.TextLog(describe(e), level=rr.TextLogLevel.INFO))
        n += 1
    rec.flush()
    rec.disconnect()
    return ReplaySummary(n, samples, t0, t1)
