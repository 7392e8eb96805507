"""The live side of a home: robots' states and FK-posed part boxes, and what one state message changes.

A robot is an object of a `Robot` class; its state message moves its base (the object's pose), its
part boxes (base, torso, arm links, hand, head: a spatial index of their own, so `near` sees the
live arm) and what it holds. Closing the hand with the grasp point inside a pickable object takes
hold of it; while held, the object's pose follows the grasp frame (the offset at the grasp is
kept); opening the hand lets go where it is.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace

import pinocchio as pin

from kinematics.grasp_poses import BasePose

from .errors import UnknownObjectError
from .events import Event, EventHub
from .history import History, thinnable
from .objects import Pose, Size, TwinObject
from .ontology import Ontology
from .relations import NEAR_M, Box, SpatialIndex
from .robot_parts import PartBox, RobotParts, enclosing
from .robot_body import CLOSED_AT, RobotBody, grasp_point_in, hand_closure, object_frame, planar_pose
from .robot_state import JointTable, RobotState, StateUpdate

ROBOT_CLASS = "Robot"
# Live-only events are not written one by one: their seqs are reserved in the store this many at a time
# (one small write per block), so that after a kill the next seq is above every seq ever published.
SEQ_BLOCK = 1000


@dataclass
class RobotLive:
    """One robot's live state, its grasp frame, the held object's offset from it, and when it was last sampled."""

    state: RobotState
    world_T_grasp: pin.SE3
    grasp_T_held: pin.SE3 | None = None
    last_sample: float = -math.inf  # time of the last state stored as a history sample


@dataclass(frozen=True)
class Step:
    """What one state message does: the new state and body, the objects it sets, the ones whose relations may change."""

    robot: str
    state: RobotState
    parts: dict[str, Box]
    world_T_grasp: pin.SE3
    grasp_T_held: pin.SE3 | None
    targets: dict[str, TwinObject]
    touched: frozenset[str]


class LiveHome:
    """Per home: the robots' live states, the event counter, the event hub and the history (loaded on first use)."""

    def __init__(self, mark: tuple[int, float] | None = None,
                 stored_robots: Mapping[str, RobotState] | None = None) -> None:
        self.robots: dict[str, RobotLive] = {}
        self.counter = mark  # (last seq, last event time) published; None before the first event
        self.mark = mark  # the stored twin:lastEvent: (seq reserved up to, time)
        self.stored_robots: dict[str, RobotState] = dict(stored_robots or {})
        self.hub = EventHub()
        self.history: History | None = None  # built with the hub's log, on first use
        self.pending: list[Event] = []  # telemetry events made, not yet stored (samples) and published

    def next_events(self, objects: Mapping[str, TwinObject], source: str, changes: Mapping[str, TwinObject | None],
                    robots: Mapping[str, RobotState], sample: bool) -> tuple[list[Event], Event]:
        """A write's event (live-only if a robot's unsampled motion) and every event its commit stores.

        A home from before events records a `create` event of every object first. Event times never
        decrease; a robot's messages carry its own clock."""
        stored: list[Event] = []
        if self.counter is None:
            stored.append(Event(1, time.time(), "create", dict(objects)))
        seq, last_time = self.counter or (stored[0].seq, stored[0].time)
        t = max(last_time, *(r.time for r in robots.values())) if robots else max(last_time, time.time())
        event = Event(seq + 1, t, source, changes, robots)
        if source == "robot" and not sample and thinnable(event, {}):
            return stored, replace(event, stored=False)
        return [*stored, event], event

    def mark_for(self, event: Event) -> tuple[int, float]:
        """The stored counter after `event` (never below a reservation already made)."""
        return max(event.seq, self.mark[0] if self.mark else 0), event.time

    def committed(self, stored: list[Event], event: Event, mark: tuple[int, float]) -> None:
        """Take in a committed write: counter, stored robot states, sample times; publish its events in seq order."""
        self.counter, self.mark = (event.seq, event.time), mark
        self.stored_robots.update(event.robots)
        for rid, state in event.robots.items():
            if event.stored and rid in self.robots:
                self.robots[rid].last_sample = state.time
        for e in stored:
            self.hub.publish(e)
            if self.history is not None:
                self.history.add(e)
        if not event.stored:
            self.hub.publish(event)

    def telemetry(self, state: RobotState, sample: bool) -> None:
        """Queue a robot-only event of `state` (a stored history sample if `sample`) until `flushed`.

        The counter moves on now; the events are published once the samples among them are stored."""
        seq, last_time = self.counter  # type: ignore[misc]  # telemetry follows the home's first event
        event = Event(seq + 1, max(last_time, state.time), "robot", {}, {state.robot: state}, stored=sample)
        self.counter = (event.seq, event.time)
        if sample:
            self.robots[state.robot].last_sample = state.time
        self.pending.append(event)

    def pending_write(self) -> tuple[list[Event], tuple[int, float] | None, dict[str, RobotState]]:
        """What the queued events need stored: the samples, the new mark (None: no write needed), robot states."""
        stored = [e for e in self.pending if e.stored]
        robots = {rid: r for e in stored for rid, r in e.robots.items()}
        reserved = self.mark[0] if self.mark else 0
        live = [e.seq for e in self.pending if not e.stored]
        if not self.pending or (not stored and max(live) <= reserved):
            return [], None, {}
        top = max(live) + SEQ_BLOCK - 1 if live and max(live) > reserved else 0
        return stored, (max(top, reserved, stored[-1].seq if stored else 0), self.pending[-1].time), robots

    def flushed(self, mark: tuple[int, float] | None, robots: Mapping[str, RobotState]) -> None:
        """The queued events' write (if any) landed: publish them in seq order."""
        if mark is not None:
            self.mark = mark
        self.stored_robots.update(robots)
        for e in self.pending:
            self.hub.publish(e)
            if e.stored and self.history is not None:
                self.history.add(e)
        self.pending.clear()

    def state_of(self, rid: str) -> RobotState | None:
        """The robot's live state (None before its first message)."""
        live = self.robots.get(rid)
        return live.state if live is not None else self.stored_robots.get(rid)

    def install(self, step: Step, parts: RobotParts) -> tuple[RobotLive | None, dict[str, Box]]:
        """Make a step's state and body current; returns what they replaced (for `restore`)."""
        before = self.robots.get(step.robot)
        self.robots[step.robot] = RobotLive(step.state, step.world_T_grasp, step.grasp_T_held,
                                            before.last_sample if before else -math.inf)
        return before, parts.place(step.robot, step.parts)

    def restore(self, rid: str, undo: tuple[RobotLive | None, dict[str, Box]], parts: RobotParts) -> None:
        """Undo `install` (the write it belonged to was refused)."""
        before, boxes = undo
        parts.place(rid, boxes)
        if before is None:
            self.robots.pop(rid, None)
        else:
            self.robots[rid] = before


def flips(rid: str, candidates: frozenset[str], objects: Mapping[str, TwinObject], index: SpatialIndex,
          parts: RobotParts, held: str | None) -> set[str]:
    """The candidates whose nearness to the robot (its posed parts or its base box) differs from their relations."""
    out = set()
    robot = objects.get(rid)
    base = Box(robot.pose, robot.size) if robot is not None else None
    ids = [oid for oid in candidates if oid in objects and oid != rid and oid != held]
    boxes = [index.box(oid) for oid in ids]
    for oid, box, gap in zip(ids, boxes, parts.gaps(rid, boxes)):
        now, was = gap <= NEAR_M, rid in objects[oid].relations.near
        if now and not was:
            out.add(oid)
        elif was and not now and not (base is not None and base.gap(box) <= NEAR_M):
            out.add(oid)
    return out


def check_robot(onto: Ontology, objects: Mapping[str, TwinObject], home: str, rid: str) -> TwinObject:
    """The robot's object; UnknownObjectError if the home has no such robot."""
    o = objects.get(rid)
    if o is None or not onto.is_a(o.cls, ROBOT_CLASS):
        robots = sorted(k for k, v in objects.items() if onto.is_a(v.cls, ROBOT_CLASS))
        raise UnknownObjectError(f"unknown robot {rid!r} in home {home!r}; robots: {', '.join(robots) or 'none'}")
    return o


def initial_state(robot: TwinObject, table: JointTable, time: float = 0.0) -> RobotState:
    """A robot's state before any message: joints at the model's defaults, base where its object stands."""
    return RobotState(robot.id, time, table.defaults(), BasePose(robot.pose.x, robot.pose.y, robot.pose.yaw))


def boxes(parts: Mapping[str, tuple[Pose, Size]]) -> dict[str, Box]:
    return {name: PartBox(pose, size) for name, (pose, size) in parts.items()}


def resume(body: RobotBody, robot: TwinObject, state: RobotState, objects: Mapping[str, TwinObject]) -> Step:
    """A robot's body for a stored state (after a restart): part boxes, and the held object's offset as it lies."""
    poses, world_T_grasp = body.pose(state.joints, state.base)
    held = objects.get(state.held) if state.held is not None else None
    offset = world_T_grasp.actInv(object_frame(held.pose)) if held is not None else None
    return Step(robot.id, state, boxes(poses), world_T_grasp, offset, {}, frozenset())


def step(onto: Ontology, objects: Mapping[str, TwinObject], index: SpatialIndex, live: LiveHome, parts_now: RobotParts,
         body: RobotBody, robot: TwinObject, current: RobotState, update: StateUpdate, now: float) -> Step:
    """Apply one validated state message to a robot: new state, part boxes, grasp or release, objects to set."""
    from .tasks.effects import set_state  # the planner's rule for isPickedUp (tasks imports the world)

    new = update.applied_to(current, now)
    rl = live.robots.get(robot.id)
    # Telemetry often repeats the pose (a robot standing still): then the body and its nearness stay as they are.
    still = rl is not None and new.joints == current.joints and new.base == current.base \
        and parts_now.around(robot.id) is not None
    if still:
        parts, world_T_grasp = parts_now.by_robot[robot.id], rl.world_T_grasp  # type: ignore[union-attr]
    else:
        poses, world_T_grasp = body.pose(new.joints, new.base)
        parts = boxes(poses)
    grasp_T_held = rl.grasp_T_held if rl else None
    targets: dict[str, TwinObject] = {}
    base = new.base
    if (base.x, base.y, base.yaw) != (robot.pose.x, robot.pose.y, robot.pose.yaw):
        targets[robot.id] = robot.with_(pose=Pose(base.x, base.y, robot.pose.z, base.yaw))
    closed_now = hand_closure(new.joints, body.robot) >= CLOSED_AT
    held = new.held
    if held is not None and (not closed_now or held not in objects):
        if held in objects:
            targets[held] = set_state(onto, objects[held], isPickedUp=False)
        held, grasp_T_held = None, None
    elif held is None and closed_now and hand_closure(current.joints, body.robot) < CLOSED_AT:
        held = _grasped(onto, objects, index, robot.id, world_T_grasp)
        if held is not None:
            grasp_T_held = world_T_grasp.actInv(object_frame(objects[held].pose))
            targets[held] = set_state(onto, objects[held], isPickedUp=True)
    if held is not None and grasp_T_held is not None:
        o = targets.get(held, objects[held])
        targets[held] = o.with_(pose=planar_pose(world_T_grasp * grasp_T_held))
    touched: set[str] = set()
    if not still:
        touched = index.around(enclosing(parts.values()))
        before = parts_now.around(robot.id)
        if before is not None:
            touched |= index.around(before)
        touched.add(robot.id)
    state = RobotState(new.robot, new.time, new.joints, new.base, held)
    return Step(robot.id, state, parts, world_T_grasp, grasp_T_held, targets, frozenset(touched))


def _grasped(onto: Ontology, objects: Mapping[str, TwinObject], index: SpatialIndex, rid: str,
             world_T_grasp: pin.SE3) -> str | None:
    """The smallest pickable object whose box holds the grasp point, if any."""
    g = world_T_grasp.translation
    probe = Box(Pose(float(g[0]), float(g[1]), float(g[2])), Size(1e-3, 1e-3, 1e-3))
    found = []
    for oid in index.around(probe, margin=0.1):
        o = objects.get(oid)
        if o is None or oid == rid or not onto.is_a(o.cls, "Pickable"):
            continue
        if grasp_point_in(world_T_grasp, o.pose, o.size):
            found.append((o.size.x * o.size.y * o.size.z, oid))
    return min(found)[1] if found else None
