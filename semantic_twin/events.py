"""Change events of a home: the event value, its facts in the store's per-home events graph, and live fan-out.

Every committed change appends one event in the same SPARQL update as the change itself (the world
splices `event_quads` into its DELETE/INSERT). The graph `…/events/<home>` holds one resource per
stored event (`<…/events/<home>/<seq>> twin:event "<json, base64; zlib first if large>"`), the home's sequence counter
(`twin:lastEvent "<seq> <time>"`: the last stored seq, or above it the last seq reserved for live-only events,
which are published without a write) and each robot's latest stored state (`twin:robotState`), so the log,
the counter and the change can never disagree after a crash, and no seq is handed out twice.
"""

from __future__ import annotations

import base64
import bisect
import functools
import json
import queue
import threading
import zlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import pyoxigraph as ox

from .codec import EVENTS_NS, TWIN
from .objects import TwinObject
from .robot_state import RobotState

EVENT = TWIN + "event"
LAST = TWIN + "lastEvent"  # "<seq> <time>": one literal, so a write replaces one quad for its counter
ROBOT_STATE = TWIN + "robotState"
SOURCES = ("create", "rest", "sparql", "python", "task", "robot", "compaction")


def events_graph(home: str) -> str:
    """IRI of a home's events graph."""
    return EVENTS_NS + home


def event_iri(home: str, seq: int) -> str:
    return f"{EVENTS_NS}{home}/{seq}"


def robot_iri(home: str, robot: str) -> str:
    return f"{EVENTS_NS}{home}/robot/{robot}"


@dataclass(frozen=True)
class Event:
    """One committed change of a home: objects set (None: removed) and robot states, with its seq and time."""

    seq: int
    time: float
    source: str
    objects: Mapping[str, TwinObject | None] = field(default_factory=dict)
    robots: Mapping[str, RobotState] = field(default_factory=dict)
    stored: bool = True  # False: a telemetry event between history samples, published live only

    def as_dict(self) -> dict[str, Any]:
        """The JSON shape: {seq, time, source, objects: {id: object | null}, robots: {id: state}}."""
        return {"seq": self.seq, "time": self.time, "source": self.source,
                "objects": {k: (o.as_dict() if o is not None else None) for k, o in self.objects.items()},
                "robots": {k: r.as_dict() for k, r in self.robots.items()}}

    @functools.cached_property
    def _json(self) -> str:
        return json.dumps(self.as_dict(), separators=(",", ":"), allow_nan=False)

    def to_json(self) -> str:
        """The JSON text (built once: every subscriber sends the same)."""
        return self._json

    @functools.cached_property
    def sse_frame(self) -> bytes:
        """The event as one Server-Sent Events frame, `id:` its seq (built once, for every subscriber)."""
        return f"id: {self.seq}\nevent: change\ndata: {self._json}\n\n".encode()

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Event:
        return cls(int(d["seq"]), float(d["time"]), str(d["source"]),
                   {k: (TwinObject.from_dict(o) if o is not None else None) for k, o in d["objects"].items()},
                   {k: RobotState.from_dict(r) for k, r in d["robots"].items()})


def robot_literal(state: RobotState) -> str:
    """A robot state as the N-Triples literal stored for it."""
    return str(ox.Literal(json.dumps(state.as_dict(), separators=(",", ":"), allow_nan=False)))


def event_quads(home: str, stored: list[Event], counter_before: tuple[int, float] | None, counter: tuple[int, float],
                robots: Mapping[str, RobotState], robots_before: Mapping[str, RobotState]) -> tuple[str, str]:
    """The DELETE and INSERT quad blocks that store events, advance the (seq, time) counter and set robot states."""
    g = events_graph(home)
    deletes, inserts = [], [f'<{g}> <{LAST}> "{counter[0]} {counter[1]!r}" .']
    if counter_before is not None:
        deletes.append(f'<{g}> <{LAST}> "{counter_before[0]} {counter_before[1]!r}" .')
    for event in stored:
        inserts.append(f'<{event_iri(home, event.seq)}> <{EVENT}> "{pack(event.to_json())}" .')
    for rid, state in robots.items():
        s = f"<{robot_iri(home, rid)}>"
        if rid in robots_before:
            deletes.append(f"{s} <{ROBOT_STATE}> {robot_literal(robots_before[rid])} .")
        inserts.append(f"{s} <{ROBOT_STATE}> {robot_literal(state)} .")
    return (f"GRAPH <{g}> {{ {' '.join(deletes)} }}" if deletes else "", f"GRAPH <{g}> {{ {' '.join(inserts)} }}")


# Below this many bytes of JSON an event is stored uncompressed: a one-object move's event (794 bytes of JSON
# on a 10k home) then takes 1,060 bytes of base64 instead of 556, and packs in 3 instead of 18 µs (/tmp
# script), inside a ~0.3 ms move (bench/kb.py); larger events (a robot sample with 48 joints, a home's
# `create` event) are still compressed.
PACK_MIN_BYTES = 1024


def pack(text: str) -> str:
    """JSON as stored: base64-encoded (nothing for SPARQL to unescape), zlib-compressed first if large."""
    data = text.encode()
    return base64.b64encode(zlib.compress(data, 1) if len(data) >= PACK_MIN_BYTES else data).decode()


def unpack(stored: str) -> str:
    """The JSON text of a stored event literal (JSON starts with `{`, which no zlib header does)."""
    data = base64.b64decode(stored)
    return (data if data[:1] == b"{" else zlib.decompress(data)).decode()


def read_counter(values: Callable[[str, str, str], list[str]], home: str) -> tuple[int, float] | None:
    """A home's (last seq stored or reserved, event time) from the store (`Store.values`), None before its first event."""
    g = events_graph(home)
    marks = [v.split() for v in values(g, LAST, g)]
    if not marks:
        return None
    return max((int(seq), float(t)) for seq, t in marks)


def decode_stored(quads: Iterable[ox.Quad | ox.Triple]) -> tuple[list[Event], dict[str, RobotState]]:
    """A home's events graph as (stored events in seq order, latest robot states)."""
    events: list[Event] = []
    robots: dict[str, RobotState] = {}
    for q in quads:
        p, value = q.predicate.value, q.object
        if not isinstance(value, ox.Literal):
            continue
        if p == EVENT:
            events.append(Event.from_dict(json.loads(unpack(value.value))))
        elif p == ROBOT_STATE:
            state = RobotState.from_dict(json.loads(value.value))
            robots[state.robot] = state
    events.sort(key=lambda e: e.seq)
    return events, robots


class Subscription:
    """The events of one home after a seq, in order: the backlog first, then each new one as it is committed."""

    def __init__(self, hub: EventHub, notify: Callable[[], None] | None = None) -> None:
        self._hub = hub
        self._queue: queue.SimpleQueue[Event] = queue.SimpleQueue()
        self.notify = notify  # called from the writer's thread after each event is queued (e.g. wake an event loop)

    def put(self, event: Event) -> None:
        self._queue.put(event)
        if self.notify is not None:
            self.notify()

    def get(self, timeout: float | None = None) -> Event | None:
        """The next event, or None if none came within `timeout` seconds."""
        try:
            return self._queue.get(timeout=timeout) if timeout != 0 else self._queue.get_nowait()
        except queue.Empty:
            return None

    def drain(self) -> list[Event]:
        """Every event already queued, without waiting."""
        out = []
        while (e := self.get(0)) is not None:
            out.append(e)
        return out

    def close(self) -> None:
        self._hub.unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class EventHub:
    """A home's event log in this process: the stored events in seq order (once loaded) and the live subscribers."""

    def __init__(self) -> None:
        self.events: list[Event] | None = None  # None until `load`: subscribing to new events needs no log
        self._seqs: list[int] = []
        self._subscribers: list[Subscription] = []
        self._lock = threading.Lock()

    def load(self, events: list[Event]) -> None:
        """Hold the stored log (seq order); later stored events are appended as they are published."""
        with self._lock:
            self.events = list(events)
            self._seqs = [e.seq for e in self.events]

    def after(self, seq: int, limit: int | None = None) -> list[Event]:
        """Stored events with seq > `seq`, oldest first (the log must be loaded)."""
        assert self.events is not None, "EventHub.after before load"
        i = bisect.bisect_right(self._seqs, seq)
        return self.events[i: None if limit is None else i + limit]

    def publish(self, event: Event) -> None:
        """Record a committed event (stored ones join a loaded log) and hand it to every subscriber."""
        with self._lock:
            if event.stored and self.events is not None:
                self.events.append(event)
                self._seqs.append(event.seq)
            subscribers = list(self._subscribers)
        for s in subscribers:
            s.put(event)

    def subscribe(self, after: int | None = None, notify: Callable[[], None] | None = None) -> Subscription:
        """A subscription to new events; with `after` (log loaded), the stored events after that seq come first."""
        sub = Subscription(self, notify)
        with self._lock:
            for e in self.after(after) if after is not None else ():
                sub._queue.put(e)
            self._subscribers.append(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            if sub in self._subscribers:
                self._subscribers.remove(sub)
