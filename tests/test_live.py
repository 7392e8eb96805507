"""The live twin in-process: robot state messages, the held object, events from every path, history `at` a time."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from semantic_twin.errors import InvalidRobotStateError, InvalidTimeError, UnknownObjectError
from semantic_twin.grasp_drive import HAND_OPEN, LIFT_M, grasp_messages, standing_pose
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World
from semantic_twin.world_at import ReadOnlyError

H = "paper_lab"


@pytest.fixture
def lab(ontology: Ontology) -> World:
    w = World(EmbeddedStore(None), ontology)
    w.load_bundled_scene(H)
    return w


def drive(world: World, t0: float) -> list[dict]:
    return grasp_messages(world, H, "cup", standing_pose(world, H, "cup", "tiago"), support="table2", t0=t0)


def test_a_grasp_by_state_messages_alone(lab: World) -> None:
    t0 = time.time() + 1000.0
    msgs = drive(lab, t0)
    cup_before = lab.get(H, "cup")
    sub = lab.subscribe(H, after=lab.events(H)[-1].seq)
    worlds = []
    for m in msgs:
        state = lab.set_robot_state(H, "tiago", m)
        worlds.append((state, lab.get(H, "cup"), lab.get(H, "tiago")))
    # Held after the hand closed on it, flagged isPickedUp, lifted with the torso, near the hand.
    state, cup, robot = worlds[-1]
    assert state.held == "cup" and cup.state["isPickedUp"] is True
    assert worlds[-3][0].held is None and worlds[-2][0].held == "cup"
    assert cup.pose.z == pytest.approx(cup_before.pose.z + LIFT_M, abs=1e-6)
    assert cup.relations.on_top_of is None and worlds[-2][1].relations.on_top_of == "table2"
    assert "tiago" in cup.relations.near and "cup" in robot.relations.near
    assert "cup" in lab.robot_parts(H, "tiago")["hand"]
    assert lab.robot_state(H, "tiago") == state and (state.base.x, state.base.y) == (robot.pose.x, robot.pose.y)
    # It moves with the hand: turning the shoulder swings the cup round it.
    turned = lab.set_robot_state(H, "tiago", {"time": msgs[-1]["time"] + 0.1,
                                              "joints": {"arm_1_joint": state.joints["arm_1_joint"] + 0.3}})
    swung = lab.get(H, "cup")
    assert turned.held == "cup" and math.dist((swung.pose.x, swung.pose.y), (cup.pose.x, cup.pose.y)) > 0.05
    assert swung.pose.z == pytest.approx(cup.pose.z, abs=0.05)
    # The stream reported every step, in order, each with the state it set.
    events = sub.drain()
    assert [e.robots["tiago"].time for e in events] == [m["time"] for m in msgs] + [msgs[-1]["time"] + 0.1]
    assert all(b.seq > a.seq for a, b in zip(events, events[1:]))
    assert all(e.source == "robot" for e in events)
    # `at` each step's time answers with that step's world (every step here is 0.1 s apart: all stored).
    assert all(e.stored for e in events)
    for (state, cup, robot), m in zip(worlds, msgs):
        past = lab.at(H, m["time"])
        assert past.get(H, "cup") == cup and past.get(H, "tiago") == robot
        assert past.robot_state(H, "tiago") == state
        assert [o.id for o in past.objects(H, near="tiago")] == [o.id for o in lab.at(H, m["time"]).objects(H, near="tiago")]
    assert lab.at(H, t0 - 0.5).get(H, "cup") == cup_before
    assert lab.at(H, msgs[-1]["time"]).heaters_for(H, "cup")[0].id == "microwave"
    # Opening the hand lets go where it is.
    released = lab.set_robot_state(H, "tiago", {"time": msgs[-1]["time"] + 0.2, "joints": HAND_OPEN})
    assert released.held is None and lab.get(H, "cup").state["isPickedUp"] is False
    assert lab.get(H, "cup").pose == swung.pose


def test_bad_state_messages_change_nothing(lab: World) -> None:
    before = lab.robot_state(H, "tiago")
    seq = lab.events(H)[-1].seq
    for bad in ({"joints": {"arm_1_joint": 9.0}}, {"joints": {"wrist": 0.0}}, {"base": {"x": math.nan}},
                {"time": before.time - 1.0}):
        with pytest.raises(InvalidRobotStateError):
            lab.set_robot_state(H, "tiago", bad)
    with pytest.raises(UnknownObjectError, match="unknown robot 'cup'"):
        lab.set_robot_state(H, "cup", {})
    assert lab.robot_state(H, "tiago") == before and lab.events(H)[-1].seq == seq


def test_every_write_path_appends_one_event_in_order(lab: World) -> None:
    from semantic_twin.tasks import TaskRequest, simulate

    start = lab.events(H)[-1].seq
    lab.move(H, "apple", {"x": 3.0, "y": -3.3, "z": 0.75})
    lab.update(H, "cup", state={"isDirty": True}, source="rest")
    lab.sparql_update('DELETE { ?b :isDirty false } INSERT { ?b :isDirty true } WHERE { ?b a :Bowl ; :isDirty false }',
                      home=H)
    lab.set_robot_state(H, "tiago", {"joints": {"head_1_joint": 0.2}})
    sim = simulate(lab, H, TaskRequest("open", "fridge"))
    sim.commit()
    lab.remove(H, "knife")
    events = lab.events(H, after=start)
    assert [e.source for e in events] == ["python", "rest", "sparql", "robot", "task", "python"]
    assert [e.seq for e in events] == list(range(start + 1, start + 7))
    assert events[0].objects["apple"].pose.x == 3.0 and events[2].objects["bowl"].state["isDirty"] is True
    assert events[5].objects["knife"] is None and events[4].objects["fridge"].state["isOpen"] is True
    assert all(b.time >= a.time for a, b in zip(events, events[1:]))
    assert lab.history(H, "knife")[-1][2] is None
    with pytest.raises(UnknownObjectError):
        lab.history(H, "unicorn")


def test_history_and_robot_state_survive_a_restart(tmp_path: Path, ontology: Ontology) -> None:
    w = World(EmbeddedStore(tmp_path / "store"), ontology)
    w.load_bundled_scene(H)
    t0 = time.time() + 1000.0
    msgs = drive(w, t0)
    for m in msgs:
        w.set_robot_state(H, "tiago", m)
    held_cup = w.get(H, "cup")
    events = [e.as_dict() for e in w.events(H)]
    w.close()
    w = World(EmbeddedStore(tmp_path / "store"), ontology)
    assert [e.as_dict() for e in w.events(H)] == events
    state = w.robot_state(H, "tiago")
    assert state.held == "cup" and state.time == msgs[-1]["time"]
    assert "cup" in w.robot_parts(H, "tiago")["hand"]  # the body is posed again from the stored state
    # The next message carries on: seq continues, the cup still follows the hand.
    w.set_robot_state(H, "tiago", {"time": msgs[-1]["time"] + 0.1, "joints": {"torso_lift_joint": 0.3}})
    assert w.events(H)[-1].seq == events[-1]["seq"] + 1
    assert w.get(H, "cup").pose.z == pytest.approx(held_cup.pose.z + 0.1, abs=1e-6)
    assert w.at(H, msgs[0]["time"]).get(H, "cup").pose.z == pytest.approx(0.75)
    w.close()


def test_telemetry_is_sampled_into_history_and_compaction_keeps_object_changes(ontology: Ontology) -> None:
    w = World(EmbeddedStore(None), ontology, robot_history_hz=10.0)
    w.load_bundled_scene(H)
    t0 = time.time() + 1000.0
    sub = w.subscribe(H)
    for k in range(100):  # 1 s of 100 Hz head motion
        w.set_robot_state(H, "tiago", {"time": t0 + k / 100, "joints": {"head_2_joint": 0.3 * math.sin(k / 10)}})
        if k == 50:
            w.move(H, "apple", {"x": 3.0, "y": -3.3, "z": 0.75})
    live = sub.drain()
    assert len(live) == 101  # the stream has every message
    stored = [e for e in w.events(H) if e.source == "robot"]
    assert 10 <= len(stored) <= 12  # the history has at least 10 Hz
    assert w.robot_state(H, "tiago").time == t0 + 99 / 100  # the live state follows every message
    kept, dropped = w.compact(H, before=t0 + 2.0, hz=2.0)
    assert dropped > 0
    events = w.events(H)
    assert [e.source for e in events].count("python") == 1 and events[0].source == "create"
    samples = [e.time for e in events if e.source == "robot"][:-1]  # the last one keeps the latest state
    assert len(samples) >= 2 and all(b - a >= 0.5 - 1e-9 for a, b in zip(samples, samples[1:]))
    assert events[-1].robots["tiago"] == stored[-1].robots["tiago"]
    assert w.at(H, t0 + 0.6).get(H, "apple").pose.x == 3.0
    with pytest.raises(InvalidTimeError):
        w.at(H, 1000.0)


def test_the_past_is_read_only(lab: World) -> None:
    past = lab.at(H, time.time())
    with pytest.raises(ReadOnlyError):
        past.move(H, "cup", {"x": 1.0, "y": 1.0})
    with pytest.raises(ReadOnlyError):
        past.set_robot_state(H, "tiago", {})
    assert lab.get(H, "cup").pose.x == 3.34


def test_the_replay_command_writes_a_recording_that_verifies(tmp_path: Path, ontology: Ontology) -> None:
    import subprocess
    import sys

    data = tmp_path / "data"
    w = World.open(data, ontology=ontology)
    w.load_bundled_scene(H)
    t0 = time.time() + 1000.0
    msgs = drive(w, t0)
    for m in msgs:
        w.set_robot_state(H, "tiago", m)
    w.close()
    out = tmp_path / "out.rrd"
    bin_dir = Path(sys.executable).parent
    run = subprocess.run([str(bin_dir / "semantic-twin"), "replay", "--data", str(data), "--home", H,
                          "--from", str(t0), "--rrd", str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert f"{len(msgs) - 1} events" in run.stdout  # the one at --from is the starting world
    verify = subprocess.run([str(bin_dir / "rerun"), "rrd", "verify", str(out)], capture_output=True, text=True,
                            timeout=120)
    assert verify.returncode == 0, verify.stderr
    bad = subprocess.run([str(bin_dir / "semantic-twin"), "replay", "--data", str(data), "--from", "soon",
                          "--rrd", str(out)], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "InvalidTimeError" in bad.stderr


def test_feasibility_seeds_its_grasp_from_the_live_arm(lab: World) -> None:
    import numpy as np

    from semantic_twin.tasks import Planner, Reach
    from semantic_twin.tasks.reach import Motion

    class SeenReach(Reach):
        """The real checker, remembering the arm configuration each check started from."""

        seen: list = []

        def check(self, target, base, obstacles, motion=Motion()):  # type: ignore[no-untyped-def]
            self.seen.append(motion.q_current)
            return super().check(target, base, obstacles, motion)

    planner = Planner(lab, reach=SeenReach())
    assert planner.feasibility(H, "pick", "cup").feasible
    assert SeenReach.seen[-1] is None  # no state message yet: the neutral seed
    t0 = time.time() + 1000.0
    for m in drive(lab, t0)[:-2]:  # the arm at the grasp, the hand still open
        lab.set_robot_state(H, "tiago", m)
    live = np.array([lab.robot_state(H, "tiago").joints[n] for n in planner.reach.robot.joint_names])
    result = planner.feasibility(H, "pick", "cup", allow_base_motion=False)
    assert result.feasible and np.array_equal(SeenReach.seen[-1], live)


def test_a_robot_standing_still_keeps_its_body_and_what_is_near_it(lab: World) -> None:
    t0 = time.time() + 1000.0
    msgs = drive(lab, t0)
    for m in msgs[:-1]:  # at the grasp pose, the hand still open
        lab.set_robot_state(H, "tiago", m)
    parts, near = lab.robot_parts(H, "tiago"), lab.get(H, "cup").relations.near
    sub = lab.subscribe(H)
    last = msgs[-2]["time"]
    for k in range(1, 4):  # the same pose again, only the clock moves on
        lab.set_robot_state(H, "tiago", {"time": last + 0.01 * k, "joints": msgs[-2]["joints"]})
    assert [e.robots["tiago"].time for e in sub.drain()] == [last + 0.01 * k for k in range(1, 4)]
    assert lab.robot_parts(H, "tiago") == parts and "cup" in parts["hand"]
    assert lab.get(H, "cup").relations.near == near and "tiago" in near
    lab.set_robot_state(H, "tiago", msgs[-1])  # and then it moves: the hand closes on the cup
    assert lab.robot_state(H, "tiago").held == "cup"
