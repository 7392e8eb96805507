"""The World's live-twin methods: robot state messages, the event log and its subscription, history and `at`.

Mixed into `World`, which provides the store, the image cache (`_home`), the write path (`_apply`,
whose commit appends the event in the same update) and `_live` (one `LiveHome` per home).
"""

from __future__ import annotations

import json
import math
import threading
import time as _time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeVar


from .errors import InvalidTimeError, UnknownObjectError
from .events import (EVENT, ROBOT_STATE, Event, Subscription, decode_stored, event_iri, event_quads, events_graph,
                     pack, read_counter)
from .history import History, compact
from .live import LiveHome, check_robot, flips, initial_state, resume, step
from .objects import TwinObject
from .robot_state import JointTable, RobotState, StateUpdate, parse_message

T = TypeVar("T")

DEFAULT_ROBOT_HISTORY_HZ = 10.0
# A sample is due a little before a full period has passed, so a source at exactly the history rate
# (with jitter) is kept whole rather than every other message: history holds at least robot_history_hz.
SAMPLE_SLACK = 0.9


@dataclass
class RobotKit:
    """The robot model shared by every home's robots (TIAGo), loaded on first use."""

    @cached_property
    def model(self):  # noqa: ANN201 - a TiagoModel, imported late (Pinocchio loads in ~1 s)
        from kinematics.robot import TiagoModel

        return TiagoModel()

    @cached_property
    def body(self):  # noqa: ANN201 - a RobotBody
        from .robot_body import RobotBody

        return RobotBody(self.model)

    @cached_property
    def table(self) -> JointTable:
        return JointTable.of(self.model)

    @property
    def loaded(self) -> bool:
        """Whether the model, its body and its joint table are loaded (nothing slow is left for first use)."""
        return all(name in self.__dict__ for name in ("model", "body", "table"))


class LiveTwin:
    """Robot state, events, history: the part of `World` that keeps the twin live and remembers it."""

    store: Any
    ontology: Any
    _lock: threading.RLock
    _live: dict[str, LiveHome]
    _kit: RobotKit
    robot_history_hz: float
    _home: Callable[[str], Any]
    _apply: Callable[..., Any]

    # --- per-home live data ----------------------------------------------------------------------
    def _live_home(self, st: Any) -> LiveHome:
        """The home's live side, created from the store (counter, robot states and bodies) on first use."""
        live = self._live.get(st.id)
        if live is not None:
            if live.robots and not len(st.parts):  # the image was reloaded: pose the robots in it again
                self._pose_robots(st, live)
            return live
        counter = read_counter(self.store.values, st.id)
        g = events_graph(st.id)
        rows = self.store.query(f"SELECT ?v WHERE {{ GRAPH <{g}> {{ ?s <{ROBOT_STATE}> ?v }} }}")
        robots = {s.robot: s for s in (RobotState.from_dict(json.loads(r["v"].value)) for r in rows)}
        live = LiveHome(counter, robots)
        self._live[st.id] = live
        self._pose_robots(st, live)
        return live

    def _pose_robots(self, st: Any, live: LiveHome) -> None:
        """Pose the robots' parts in a (re)loaded image from their last states."""
        for rid in sorted(set(live.robots) | set(live.stored_robots)):
            state = live.state_of(rid)
            if rid in st.objects and state is not None:
                live.install(resume(self._kit.body, st.objects[rid], state, st.objects), st.parts)

    def _log(self, st: Any) -> LiveHome:
        """The home's live side with its stored events and history loaded."""
        live = self._live_home(st)
        if live.hub.events is None:
            events, _ = decode_stored(t for t in self.store.triples(events_graph(st.id)) if t.predicate.value == EVENT)
            live.hub.load(events)
            live.history = History(events)
        return live

    # --- robot state -----------------------------------------------------------------------------
    @property
    def robot_model(self) -> Any:
        """The kinematics.robot.TiagoModel that poses the robots (loaded on first use)."""
        return self._kit.model

    def set_robot_state(self, home: str, robot: str, message: Mapping[str, Any]) -> RobotState:
        """Apply a state message `{"time", "joints": {name: value}, "base": {"x", "y", "yaw"}}` (any subset).

        The robot's parts, the object it holds (taken when the hand closes on it, following the grasp
        frame, let go when the hand opens) and the relations around them are updated and committed with
        the event in one transaction. A message is a stored history sample if it changes what the robot
        holds or anything beyond the robot and what it holds, or comes 1/robot_history_hz after the last
        sample; the others update the live twin and the stream but not the history. Telemetry that changes
        no object (joints and time only) writes nothing but its samples (and, every SEQ_BLOCK events, a
        seq reservation), so a kill loses at most one history interval of it.
        """
        return self.set_robot_states(home, robot, [message])[-1]

    def set_robot_states(self, home: str, robot: str, messages: Sequence[Mapping[str, Any]]) -> list[RobotState]:
        """Apply state messages in order, as `set_robot_state` does each (a batch: one lock, its samples stored together).

        Every message is validated first: a malformed one refuses the batch and changes nothing; one refused
        as it is applied (out of time order) ends the batch there, the messages before it applied."""
        kit = self._kit
        updates = [parse_message(m, kit.table) for m in messages]
        with self._lock, self.store.write_lock:
            check_robot(self.ontology, self._home(home).objects, home, robot)
            try:
                return [self._state_step(home, robot, u) for u in updates]
            finally:
                self._flush_telemetry(self._home(home))

    def try_now(self, fn: Callable[..., T], *args: Any) -> tuple[bool, T | None]:
        """(True, fn(*args)) if the embedded store's world is free this instant, else (False, None): never waits.

        For callers on an event loop: a call that would wait for a writer, or that would load the robot
        model (~1 s, the first robot call), must go to a thread instead.
        """
        if self.store.generation is None or not self._kit.loaded or not self._lock.acquire(blocking=False):
            return False, None
        try:
            if not self.store.write_lock.acquire(blocking=False):
                return False, None
            try:
                return True, fn(*args)
            finally:
                self.store.write_lock.release()
        finally:
            self._lock.release()

    def _state_step(self, home: str, robot: str, update: StateUpdate) -> RobotState:
        """One validated message: step the robot, then queue it as telemetry or commit it with its changes."""
        st = self._home(home)
        live = self._live_home(st)
        kit, obj = self._kit, st.objects[robot]
        current = live.state_of(robot) or initial_state(obj, kit.table)
        s = step(self.ontology, st.objects, st.index, live, st.parts, kit.body, obj, current, update, _time.time())
        undo = live.install(s, st.parts)
        try:
            targets = {oid: st.objects[oid] for oid in flips(robot, s.touched, st.objects, st.index, st.parts,
                                                             s.state.held)}
            if targets:
                targets[robot] = obj
            targets.update(s.targets)
            hz = self.robot_history_hz
            last = undo[0].last_sample if undo[0] is not None else -math.inf
            due = s.state.held != current.held or hz <= 0 or s.state.time - last >= SAMPLE_SLACK / hz
            # Only the events graph changes (if anything is stored at all), and this process is the store's
            # only writer: queued, and written with the rest of the batch's telemetry in one small update.
            if not targets and s.state.held == current.held and live.counter is not None \
                    and self.store.generation is not None:
                live.telemetry(s.state, due)
            else:
                self._flush_telemetry(st)
                self._apply(st, targets, source="robot", robots={robot: s.state}, sample=due)
        except BaseException:
            live.restore(robot, undo, st.parts)
            raise
        return s.state

    def _flush_telemetry(self, st: Any) -> None:
        """Store the queued telemetry's samples and seq reservation (one update, none if not needed), then publish it."""
        live = self._live_home(st)
        stored, mark, robots = live.pending_write()
        try:
            if mark is not None:
                before = {rid: live.stored_robots[rid] for rid in robots if rid in live.stored_robots}
                d, i = event_quads(st.id, stored, live.mark, mark, robots, before)
                self.store.update(f"DELETE DATA {{ {d} }} ;\nINSERT DATA {{ {i} }}")
                st.seen_generation = self.store.generation  # the home graph did not change
        except BaseException:
            live.pending.clear()  # neither stored nor published: their seqs stay unused
            raise
        live.flushed(mark, robots)

    def robot_state(self, home: str, robot: str, *, at: float | None = None) -> RobotState:
        """A robot's joints, base pose, time and held object: now, or as recorded at time `at` (epoch s)."""
        if at is not None:
            return self.at(home, at).robot_state(home, robot)
        st = self._home(home)
        obj = check_robot(self.ontology, st.objects, home, robot)
        return self._live_home(st).state_of(robot) or initial_state(obj, self._kit.table)

    def robot_parts(self, home: str, robot: str) -> dict[str, list[str]]:
        """For each part of the robot (hand, arm_1…arm_7, torso, head, base), the objects near it now."""
        st = self._home(home)
        check_robot(self.ontology, st.objects, home, robot)
        self._live_home(st)
        return st.parts.near_parts(robot, st.index, st.objects)

    # --- events ----------------------------------------------------------------------------------
    def events(self, home: str, *, after: int = 0, limit: int | None = None,
               follow: bool = False) -> list[Event] | Iterator[Event]:
        """Stored events with seq > `after` (a list), or with `follow` every event from there on, live (an iterator)."""
        with self._lock:
            live = self._log(self._home(home))
        if follow:
            return _follow(self.subscribe(home, after=after))
        return live.hub.after(after, limit)

    def subscribe(self, home: str, *, after: int | None = None,
                  notify: Callable[[], None] | None = None) -> Subscription:
        """New events of a home as they are committed (with `after`: the stored ones after that seq first).

        `notify` is called from the writer's thread after each event is queued (keep it short)."""
        with self._lock:
            st = self._home(home)
            live = self._log(st) if after is not None else self._live_home(st)
            return live.hub.subscribe(after, notify)

    # --- history ---------------------------------------------------------------------------------
    def history(self, home: str, oid: str, t0: float | None = None,
                t1: float | None = None) -> list[tuple[float, int, TwinObject | None]]:
        """(time, seq, object or None when removed) of every recorded version of an object within [t0, t1]."""
        with self._lock:
            live = self._log(self._home(home))
        if not live.history.knows(oid):  # type: ignore[union-attr]
            raise UnknownObjectError(f"object {oid!r} has no history in home {home!r}")
        return live.history.versions(oid, t0, t1)  # type: ignore[union-attr]

    def at(self, home: str, t: float) -> Any:
        """A read-only view of the home as the twin held it at time `t` (epoch s), with every query method."""
        from .world_at import WorldAt

        with self._lock:
            st = self._home(home)
            live = self._log(st)
            history: History = live.history  # type: ignore[assignment]
            objects = history.objects_at(t)
        return WorldAt(self, st, objects, t, history, self._kit)  # type: ignore[arg-type]  # self is a World

    def compact(self, home: str, *, before: float, hz: float | None = None) -> tuple[int, int]:
        """Thin stored robot samples older than `before` to `hz` (default robot_history_hz); (kept, dropped).

        Samples dropped fold their changes into the next kept event; no event of another source and no
        change of what a robot holds is dropped. One store transaction.
        """
        rate = hz if hz is not None else self.robot_history_hz
        if not (rate > 0 and math.isfinite(rate)):
            raise InvalidTimeError(f"compaction needs a positive rate in Hz, not {rate}")
        with self._lock, self.store.write_lock:
            st = self._home(home)
            live = self._log(st)
            old = {e.seq: e for e in live.hub.events or ()}
            kept = compact(list(old.values()), before, rate)
            kept_seqs = {e.seq for e in kept}
            gone = [old[s] for s in old if s not in kept_seqs] + [e for e in kept if e is not old[e.seq]]
            new = [e for e in kept if e is not old[e.seq]]
            if gone:
                g = events_graph(home)
                # A stored literal is deleted by its subject and predicate: its exact packed bytes are not kept.
                subjects = " ".join(f"<{event_iri(home, e.seq)}>" for e in gone)
                ins = " ".join(f'<{event_iri(home, e.seq)}> <{EVENT}> "{pack(e.to_json())}" .' for e in new)
                self.store.update(f"DELETE {{ GRAPH <{g}> {{ ?e <{EVENT}> ?v }} }} "
                                  f"WHERE {{ GRAPH <{g}> {{ VALUES ?e {{ {subjects} }} ?e <{EVENT}> ?v }} }} ;\n"
                                  f"INSERT DATA {{ GRAPH <{g}> {{ {ins} }} }}")
                live.hub.load(kept)
                live.history = History(kept)
            return len(kept), len(old) - len(kept)


def _follow(sub: Subscription) -> Iterator[Event]:
    with sub:
        while True:
            e = sub.get(timeout=1.0)
            if e is not None:
                yield e


__all__ = ["DEFAULT_ROBOT_HISTORY_HZ", "LiveTwin", "RobotKit"]
