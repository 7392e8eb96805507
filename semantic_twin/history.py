"""A home's history from its stored events: every object's versions and robot samples, read `at` a time; compaction.

Versions are kept per object as parallel lists sorted by time, so an object at t is one bisection,
independent of how many events the home has had; `ObjectsAt` resolves objects only as a query touches
them, and a type index of every object that ever had a type narrows class queries first.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import replace

from .errors import InvalidTimeError
from .events import Event
from .objects import TwinObject
from .robot_state import RobotState


class History:
    """Object versions and robot states of one home over time, fed with its stored events in seq order."""

    def __init__(self, events: Iterable[Event] = ()) -> None:
        self._times: dict[str, list[float]] = {}
        self._seqs: dict[str, list[int]] = {}
        self._versions: dict[str, list[TwinObject | None]] = {}
        self._robot_times: dict[str, list[float]] = {}
        self._robot_states: dict[str, list[RobotState]] = {}
        self._ever_typed: dict[str, set[str]] = {}  # type → ids that had it at some time
        self.start: float | None = None
        self.end: float | None = None
        for e in events:
            self.add(e)

    def add(self, event: Event) -> None:
        """Record a stored event (times never decrease along seq)."""
        if self.start is None:
            self.start = event.time
        self.end = event.time
        for oid, o in event.objects.items():
            last = self._versions[oid][-1] if oid in self._versions else None
            if o is not None and (last is None or last.types != o.types):
                for t in o.types:
                    self._ever_typed.setdefault(t, set()).add(oid)
            self._times.setdefault(oid, []).append(event.time)
            self._seqs.setdefault(oid, []).append(event.seq)
            self._versions.setdefault(oid, []).append(o)
        for rid, r in event.robots.items():
            self._robot_times.setdefault(rid, []).append(event.time)
            self._robot_states.setdefault(rid, []).append(r)

    def check(self, t: float) -> None:
        """InvalidTimeError unless the history covers `t`."""
        if self.start is None or t < self.start:
            since = "has no events yet" if self.start is None else f"starts at {self.start}"
            raise InvalidTimeError(f"time {t} is before the recorded history (it {since})")

    def objects_at(self, t: float) -> ObjectsAt:
        """Every object as the twin held it at time t (after all events at t), resolved as it is read."""
        self.check(t)
        return ObjectsAt(self, t)

    def version_at(self, oid: str, t: float) -> TwinObject | None:
        """One object at time t (None: absent then)."""
        times = self._times.get(oid)
        if times is None:
            return None
        i = bisect.bisect_right(times, t)
        return self._versions[oid][i - 1] if i else None

    def versions(self, oid: str, t0: float | None = None, t1: float | None = None) -> list[tuple[float, int, TwinObject | None]]:
        """(time, seq, object or None if removed) of each change of one object within [t0, t1]."""
        times = self._times.get(oid, [])
        i = 0 if t0 is None else bisect.bisect_left(times, t0)
        j = len(times) if t1 is None else bisect.bisect_right(times, t1)
        return [(times[k], self._seqs[oid][k], self._versions[oid][k]) for k in range(i, j)]

    def knows(self, oid: str) -> bool:
        return oid in self._times

    def robot_at(self, rid: str, t: float) -> RobotState | None:
        """The robot's last recorded state at or before t (None if none)."""
        self.check(t)
        times = self._robot_times.get(rid, [])
        i = bisect.bisect_right(times, t)
        return self._robot_states[rid][i - 1] if i else None


class ObjectsAt(Mapping[str, TwinObject]):
    """The objects of a home at one time, as a read-only mapping that bisects each object on first read."""

    def __init__(self, history: History, t: float) -> None:
        self._history, self._t = history, t
        self._times, self._versions = history._times, history._versions
        self._seen: dict[str, TwinObject | None] = {}

    def _lookup(self, oid: str) -> TwinObject | None:
        try:
            return self._seen[oid]
        except KeyError:
            pass
        times = self._times.get(oid)
        o = None
        if times is not None:
            if times[-1] <= self._t:  # no change after t: the last version, without a bisection
                o = self._versions[oid][-1]
            else:
                i = bisect.bisect_right(times, self._t)
                if i:
                    o = self._versions[oid][i - 1]
        self._seen[oid] = o
        return o

    def __getitem__(self, oid: str) -> TwinObject:
        o = self._seen.get(oid)  # resolved already (by ids_of_type, mostly): no second call
        if o is None:
            o = self._lookup(oid)
            if o is None:
                raise KeyError(oid)
        return o

    def get(self, oid: str, default: TwinObject | None = None) -> TwinObject | None:  # type: ignore[override]
        o = self._lookup(oid)
        return default if o is None else o

    def __contains__(self, oid: object) -> bool:
        return isinstance(oid, str) and self._lookup(oid) is not None

    def __iter__(self) -> Iterator[str]:
        lookup = self._lookup
        return (oid for oid in self._times if lookup(oid) is not None)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def ids_of_type(self, cls: str) -> set[str]:
        """Ids of the objects whose type closure holds `cls` at this time (each resolved once, for the reads after)."""
        lookup = self._lookup
        out = set()
        for oid in self._history._ever_typed.get(cls, ()):
            o = lookup(oid)
            if o is not None and cls in o.types:
                out.add(oid)
        return out


def thinnable(event: Event, held_before: dict[str, str | None]) -> bool:
    """Whether an event is a pure telemetry sample: robot motion and the held object following, nothing else."""
    if event.source != "robot" or not event.robots:
        return False
    followers = set(event.robots) | {r.held for r in event.robots.values() if r.held is not None}
    same_hold = all(held_before.get(rid, r.held) == r.held for rid, r in event.robots.items())
    return same_hold and set(event.objects) <= followers


def compact(events: list[Event], before: float, hz: float) -> list[Event]:
    """The events with telemetry samples older than `before` thinned to at most `hz` (rewritten ones are new objects).

    A dropped sample's changes are folded into the next kept event, so replaying the kept events
    yields the same world at every kept event; no event of another source, and no change of what a
    robot holds, is ever dropped.
    """
    if hz <= 0:
        raise ValueError("hz must be positive")
    period = 1.0 / hz
    kept: list[Event] = []
    held: dict[str, str | None] = {}
    last_sample: float | None = None
    carry_objects: dict[str, TwinObject | None] = {}
    carry_robots: dict[str, RobotState] = {}
    for e in events:
        drop = (e.time < before and thinnable(e, held)
                and last_sample is not None and e.time - last_sample < period)
        for rid, r in e.robots.items():
            held[rid] = r.held
        if drop:
            carry_objects.update(e.objects)
            carry_robots.update(e.robots)
            last_dropped = e
            continue
        if e.source == "robot":
            last_sample = e.time
        if carry_objects or carry_robots:
            e = replace(e, objects={**carry_objects, **e.objects}, robots={**carry_robots, **e.robots})
            carry_objects, carry_robots = {}, {}
        kept.append(e)
    if carry_objects or carry_robots:  # trailing dropped samples: keep the last one with everything folded in
        kept.append(replace(last_dropped, objects=carry_objects, robots=carry_robots))
    return kept
