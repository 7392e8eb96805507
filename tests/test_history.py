"""Events in the store (same update as the change), the history read at a time, and compaction."""

from __future__ import annotations

import base64
import zlib

import pyoxigraph as ox
import pytest

from kinematics.grasp_poses import BasePose
from semantic_twin.errors import InvalidTimeError
from semantic_twin.events import (EVENT, Event, EventHub, decode_stored, event_iri, event_quads, events_graph,
                                  read_counter)
from semantic_twin.history import History, compact
from semantic_twin.objects import Pose, Size, TwinObject
from semantic_twin.robot_state import RobotState


def cup(x: float, near: tuple[str, ...] = ()) -> TwinObject:
    from semantic_twin.objects import Relations
    return TwinObject("cup", "Cup", Pose(x, 0.0, 0.75), Size(0.08, 0.08, 0.1), types=("Cup", "HouseholdObject"),
                      relations=Relations(near=near))


def robot(t: float, x: float, held: str | None = None) -> RobotState:
    return RobotState("tiago", t, {"arm_1_joint": x}, BasePose(x, 0.0, 0.0), held)


def test_an_event_is_stored_in_the_same_update_as_the_change() -> None:
    store = ox.Store()
    graph = ox.NamedNode(events_graph("h"))
    e1 = Event(1, 10.0, "rest", {"cup": cup(1.0)})
    d, i = event_quads("h", [e1], None, (1, 10.0), {"tiago": robot(10.0, 0.1)}, {})
    store.update(f"INSERT DATA {{ GRAPH <urn:home> {{ <urn:cup> <urn:x> 1 }} {i} }}")
    e2 = Event(2, 11.0, "robot", {"cup": None}, {"tiago": robot(11.0, 0.2, "cup")})
    d, i = event_quads("h", [e2], (1, 10.0), (2, 11.0), {"tiago": robot(11.0, 0.2, "cup")}, {"tiago": robot(10.0, 0.1)})
    # A refused update (its WHERE fails) stores neither the change nor the event.
    store.update(f"DELETE {{ {d} }} INSERT {{ {i} }} WHERE {{ GRAPH <urn:home> {{ <urn:cup> <urn:x> 2 }} }}")
    events, robots = decode_stored(store.quads_for_pattern(None, None, None, graph))
    assert [e.seq for e in events] == [1] and robots["tiago"].time == 10.0
    assert read_counter(lambda s, p, g: sorted(q.object.value for q in store.quads_for_pattern(
        ox.NamedNode(s), ox.NamedNode(p), None, ox.NamedNode(g))), "h") == (1, 10.0)
    store.update(f"DELETE {{ {d} }} INSERT {{ {i} }} WHERE {{ GRAPH <urn:home> {{ <urn:cup> <urn:x> 1 }} }}")
    events, robots = decode_stored(store.quads_for_pattern(None, None, None, graph))
    assert [e.as_dict() for e in events] == [e1.as_dict(), e2.as_dict()]
    assert robots == {"tiago": robot(11.0, 0.2, "cup")}
    assert len(list(store.quads_for_pattern(None, None, None, graph))) == 4  # 2 events, the counter, the robot


def test_small_events_are_stored_plain_large_ones_compressed_and_both_read_back() -> None:
    store = ox.Store()
    graph = ox.NamedNode(events_graph("h"))
    small = Event(2, 11.0, "rest", {"cup": cup(1.0)})
    large = Event(3, 12.0, "rest", {f"cup{k}": cup(float(k)) for k in range(20)})
    store.update(f"INSERT DATA {{ {event_quads('h', [small, large], None, (3, 12.0), {}, {})[1]} }}")
    stored = {q.subject.value: base64.b64decode(q.object.value)
              for q in store.quads_for_pattern(None, None, None, graph) if q.predicate.value.endswith("event")}
    assert stored[event_iri("h", 2)] == small.to_json().encode()
    assert len(stored[event_iri("h", 3)]) < len(large.to_json()) / 2
    # An event written before small ones were stored plain (zlib, then base64) still reads back.
    older = Event(1, 10.0, "create", {"cup": cup(0.5)})
    packed = base64.b64encode(zlib.compress(older.to_json().encode(), 1)).decode()
    store.update(f'INSERT DATA {{ GRAPH <{events_graph("h")}> {{ <{event_iri("h", 1)}> <{EVENT}> "{packed}" }} }}')
    events, _ = decode_stored(store.quads_for_pattern(None, None, None, graph))
    assert [e.as_dict() for e in events] == [older.as_dict(), small.as_dict(), large.as_dict()]


def test_history_answers_each_time_with_that_times_world() -> None:
    h = History([Event(1, 10.0, "create", {"cup": cup(1.0)}), Event(2, 12.0, "rest", {"cup": cup(2.0)}),
                 Event(3, 12.0, "rest", {"cup": cup(3.0)}), Event(4, 15.0, "rest", {"cup": None})])
    with pytest.raises(InvalidTimeError, match="before the recorded history"):
        h.objects_at(9.9)
    assert h.objects_at(10.0)["cup"].pose.x == 1.0
    assert h.objects_at(11.9)["cup"].pose.x == 1.0
    assert h.objects_at(12.0)["cup"].pose.x == 3.0  # after every event at that instant
    assert "cup" not in h.objects_at(15.0) and dict(h.objects_at(15.0)) == {}
    assert h.objects_at(12.0).ids_of_type("Cup") == {"cup"} and h.objects_at(15.0).ids_of_type("Cup") == set()
    assert [(t, s) for t, s, _ in h.versions("cup", 11.0, 14.0)] == [(12.0, 2), (12.0, 3)]


def test_compaction_thins_samples_and_never_drops_an_object_change() -> None:
    events = [Event(1, 0.0, "create", {"cup": cup(0.0), "tiago": cup(0.0)})]
    seq = 1
    for k in range(1, 101):  # 100 Hz for 1 s; the hand closes on the cup at 0.5 s and carries it
        t = k / 100
        held = "cup" if t >= 0.5 else None
        seq += 1
        objects = {"cup": cup(t)} if held else {}
        events.append(Event(seq, t, "robot", objects, {"tiago": robot(t, t, held)}))
        if k == 70:
            seq += 1
            events.append(Event(seq, t, "rest", {"chair": cup(9.0)}))
    kept = compact(events, before=0.9, hz=10)
    kept_seqs = {e.seq for e in kept}
    assert len(kept) < 30
    assert all(e.seq in kept_seqs for e in events if e.source != "robot")  # every other source kept
    grasp = next(e for e in events if e.robots and e.robots["tiago"].held == "cup")
    assert grasp.seq in kept_seqs  # the change of what is held is kept
    assert all(e.seq in kept_seqs for e in events if e.time >= 0.9)  # newer than `before`: untouched
    full, thin = History(events), History(kept)
    for e in kept:  # at every kept event the world is the same as with the full log
        assert thin.objects_at(e.time) == full.objects_at(e.time)
        assert thin.robot_at("tiago", e.time) == full.robot_at("tiago", e.time)
    times = [e.time for e in kept if e.source == "robot" and e.time < 0.9]
    assert all(b - a >= 0.1 - 1e-9 or b == grasp.time for a, b in zip(times, times[1:]))


def test_a_subscription_gets_the_backlog_then_live_events_in_order() -> None:
    hub = EventHub()
    hub.load([Event(1, 1.0, "rest"), Event(2, 2.0, "rest")])
    woken = []
    with hub.subscribe(after=1, notify=lambda: woken.append(1)) as sub:
        hub.publish(Event(3, 3.0, "robot", stored=False))
        hub.publish(Event(4, 4.0, "rest"))
        assert [e.seq for e in sub.drain()] == [2, 3, 4]
        assert len(woken) == 2 and sub.get(timeout=0.01) is None
    hub.publish(Event(5, 5.0, "rest"))
    assert [e.seq for e in hub.after(2)] == [4, 5]  # live-only telemetry is not in the stored log
    assert [e.seq for e in hub.after(0, limit=2)] == [1, 2]
