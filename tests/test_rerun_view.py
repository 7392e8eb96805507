"""The Rerun recording of the twin, read back with rerun.chunk.RrdReader: layers, labels, trajectories, timing."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from semantic_twin.viz import paths
from semantic_twin.tasks import Planner, simulate
from semantic_twin.app.demo import record_demo
from semantic_twin.world import World


def rows(reader: RrdReader, entity: str, column: str) -> list[tuple[float | None, object]]:
    """(time in s or None if static, value) of every row of one entity that has `column`, in latest-at order.

    Rows at the same time are ordered by their RowId (big-endian, increasing as they were logged), as
    the viewer orders them: the later row wins.
    """
    out = []
    for chunk in reader.stream().filter(content=entity).to_chunks():
        rb = chunk.to_record_batch()
        if column not in rb.schema.names:
            continue
        times = (rb.column(paths.TIMELINE).cast(pa.int64()).to_pylist() if paths.TIMELINE in rb.schema.names
                 else [None] * rb.num_rows)
        row_ids = rb.column("rerun.controls.RowId").to_pylist()
        for t, rid, v in zip(times, row_ids, rb.column(column).to_pylist()):
            if v is not None:
                out.append((None if t is None else t / 1e9, rid, v))
    out.sort(key=lambda r: (-1.0 if r[0] is None else r[0], r[1]))
    return [(t, v) for t, _, v in out]


def value_at(history: list[tuple[float | None, object]], t: float) -> object:
    """Latest-at: the value in force at time t."""
    current = None
    for ts, v in history:
        if ts is None or ts <= t + 1e-9:
            current = v
    return current


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    world = World.open(None)
    home = world.load_bundled_scene("paper_lab")
    out = tmp_path_factory.mktemp("rerun") / "twin.rrd"
    summary = record_demo(world, home, out)
    yield summary, RrdReader(str(out)), world, home
    world.close()


def test_three_layers_have_their_entities(demo):
    summary, reader, world, home = demo
    entities = set(reader.store().schema().entity_paths())
    assert all(e.split("/")[1] in {"geometric", "physical", "semantic", "__properties"} for e in entities), \
        sorted(e for e in entities if e.split("/")[1] not in {"geometric", "physical", "semantic"})
    expected = {
        "/geometric/robot/arm_4_link/arm_4_link_0", "/geometric/robot/base_link/base_link_0",
        "/geometric/robot/head_2_link/head_2_link_0", "/physical/collision/arm_4_link",
        "/physical/trajectory/2_approach", "/physical/trajectory/2_lift", "/physical/trajectory/4_lower",
        "/physical/trajectory/drive",
        "/physical/ee_path", "/physical/grasp/approach", "/physical/grasp/grasp",
        "/semantic/relations/on_top_of", "/semantic/relations/inside", "/semantic/map", "/semantic/questions",
        "/semantic/plan",
    }
    assert expected <= entities, sorted(expected - entities)
    for o in world.objects(home):
        assert f"/semantic/labels/{o.id}" in entities
        if o.cls != "Tiago":
            assert f"/geometric/objects/{o.id}" in entities
    assert "/geometric/objects/tiago" not in entities  # the robot is drawn from its meshes
    # one timeline: no automatic log_time
    assert not any("log_time" in c for c in reader.store().schema().column_names())


def test_labels_carry_class_attributes_and_states(demo):
    summary, reader, *_ = demo
    # short labels in 3D (id and key state), the full description beside them and in the map
    cup = rows(reader, "/semantic/labels/cup", "Points3D:labels")
    assert cup[0] == (0.0, ["cup"])
    assert rows(reader, "/semantic/labels/cup", "description")[0] == (0.0, ["cup: Cup — filled (Water), room temp"])
    micro = rows(reader, "/semantic/labels/microwave", "Points3D:labels")
    assert micro[0][1] == ["microwave · closed"]
    assert rows(reader, "/semantic/labels/microwave", "description")[0][1] == \
        ["microwave: Microwave — closed, off, room temp"]
    cls = rows(reader, "/semantic/labels/microwave", "object_class")
    assert cls[0][1] == ["Microwave"]
    affordances = rows(reader, "/semantic/labels/microwave", "affordances")[0][1][0]
    assert "Heatable" in affordances and "Openable" in affordances
    boxes = rows(reader, "/geometric/objects/table2", "Boxes3D:labels")
    assert boxes[0][1] == ["table2"]
    text = rows(reader, "/semantic/map", "TextDocument:text")[0][1][0]
    assert "| cup | Cup | on table2 | filled (Water), room temp |" in text
    assert "| milk | MilkCarton | in fridge |" in text
    questions = rows(reader, "/semantic/questions", "TextDocument:text")[0][1][0]
    assert "What can be heated, and with what?" in questions and "| cup | microwave |" in questions


def test_relations_are_arrows(demo):
    _, reader, world, home = demo
    labels = rows(reader, "/semantic/relations/on_top_of", "Arrows3D:labels")[0][1]
    assert "cup onTopOf table2" in labels and "microwave onTopOf table1" in labels
    inside = rows(reader, "/semantic/relations/inside", "Arrows3D:labels")[0][1]
    assert sorted(inside) == ["milk inside fridge", "tomato inside fridge"]


def test_trajectory_lengths_and_end_effector_path(demo):
    summary, reader, *_ = demo
    assert summary.grasp_ok, summary.grasp_reason
    total = 0
    for i, name, t0, t1, n in summary.segments:
        strip = rows(reader, f"/physical/trajectory/{i}_{''.join(c if c.isalnum() else '_' for c in name).strip('_')}",
                     "LineStrips3D:strips")
        assert len(strip[0][1][0]) == n > 1 and t0 < t1
        total += n
    ee = rows(reader, "/physical/ee_path", "Points3D:positions")
    assert len(ee) == total
    # the hand reaches the grasp pose at the end of the pick's approach
    pick_index = next(i for i, name, *_ in summary.segments if name == "lift")
    approach = next(sg for sg in summary.segments if sg[0] == pick_index and sg[1] == "approach")
    grasp_pose = rows(reader, "/physical/grasp/grasp", "Transform3D:translation")
    at_contact = value_at([(t, v) for t, v in ee], approach[3])
    assert any(np.allclose(np.ravel(at_contact), np.ravel(g), atol=0.01) for _, g in grasp_pose)
    # the arm links move at every sample of every segment (send_columns)
    arm = rows(reader, "/geometric/robot/hand_palm_link", "Transform3D:translation")
    pick = [sg for sg in summary.segments if sg[0] == pick_index]
    assert len({t for t, _ in arm if pick[0][2] - 1e-6 <= t <= pick[-1][3] + 1e-6}) == sum(sg[4] for sg in pick)
    joints = rows(reader, "/physical/joints/arm_1_joint", "Scalars:scalars")
    assert len(joints) == total


def test_demo_draws_the_motions_feasibility_planned(demo):
    """One plan for both: the joint series the recording holds are feasibility's checked trajectories."""
    summary, reader, world, home = demo
    result = summary.result  # the one feasibility answer the demo asked for and played
    assert result.feasible and result.request.action == "heat" and result.motions
    planned = [(i, seg.name, seg.trajectory.positions) for i, m in sorted(result.motions.items()) for seg in m.segments]
    assert [(i, name) for i, name, _ in planned] == [(i, name) for i, name, *_ in summary.segments]
    drawn = np.array([np.ravel(v)[0] for _, v in rows(reader, "/physical/joints/arm_1_joint", "Scalars:scalars")])
    assert np.allclose(drawn, np.concatenate([q[:, 0] for *_, q in planned]), atol=1e-9)


def test_link_transforms_are_temporal_and_meshes_static(demo):
    _, reader, *_ = demo
    link = rows(reader, "/geometric/robot/arm_4_link", "Transform3D:translation")
    assert link and all(t is not None for t, _ in link)  # a static one would hide them (the trap)
    mesh = rows(reader, "/geometric/robot/arm_4_link/arm_4_link_0", "Asset3D:blob")
    assert len(mesh) == 1 and mesh[0][0] is None


def test_robot_is_assembled_at_its_base_pose(demo):
    """At t=0 the links sit where Pinocchio FK puts them, the base on the scene's tiago pose.

    (The arm's placement is checked by the end-effector path ending at the grasp pose.)"""
    import pinocchio as pin

    from kinematics.robot import TiagoModel, world_T_base

    summary, reader, world, home = demo
    me = world.get(home, "tiago")
    robot = TiagoModel()
    q = robot.full_configuration(robot.mid_configuration())
    for link in ("base_link", "torso_lift_link", "head_2_link", "wheel_left_link"):  # not moved by the arm
        expected = world_T_base(me.pose.x, me.pose.y, me.pose.yaw) * robot.fk_full(q, link)
        got = value_at(rows(reader, f"/geometric/robot/{link}", "Transform3D:translation"), 0.0)
        assert np.allclose(np.ravel(got), expected.translation, atol=1e-4), link
    # after the drive the base is at the grasp base pose
    x, y, yaw = summary.base_pose
    got = value_at(rows(reader, "/geometric/robot/base_link", "Transform3D:translation"), summary.drive[1])
    assert np.allclose(np.ravel(got)[:2], [x, y], atol=1e-6)
    assert pin  # imported for the SE3 product above


def test_heat_cup_plan_is_played_step_by_step(demo):
    """The feasibility plan for heat(cup), each step at increasing times, logged to /semantic/plan."""
    summary, reader, world, home = demo
    expected = Planner(world).feasibility(home, "heat", "cup")
    assert expected.feasible and summary.feasible, summary.feasibility_reason
    assert [text for _, text in summary.plan_steps] == [str(s) for s in expected.plan]
    assert [s.action for s in expected.plan] == ["open", "move_base", "pick", "move_base", "place", "close",
                                                 "toggle_on"]
    spans = summary.step_spans
    assert all(a < b for a, b, *_ in spans) and all(spans[i][1] <= spans[i + 1][0] + 1e-9 for i in range(len(spans) - 1))
    log = rows(reader, "/semantic/plan", "TextLog:text")
    steps = [(t, v[0]) for t, v in log if "step" in v[0]]
    assert [v for _, v in steps] == [f"heat(cup) step {i + 1}/{len(spans)}: {text}"
                                     for i, (_, _, text, _) in enumerate(spans)]
    assert [t for t, _ in steps] == pytest.approx([a for a, *_ in spans])
    assert not [v for _, v in log if "infeasible" in v[0] or "no arm motion" in v[0]]
    # the pick step plays its checked segments, from the plan's base pose; each drive is a move_base
    pick = next(sp for sp in spans if sp[3]["action"] == "pick")
    played = [sg for sg in summary.segments if pick[0] <= sg[2] <= pick[1]]
    assert [sg[1] for sg in played][-3:] == ["approach", "lift", "carry"]
    assert played[-1][3] == pytest.approx(pick[1])
    move = spans[1][3]
    assert summary.base_pose == pytest.approx((move["x"], move["y"], move["yaw"]), abs=1e-4)
    base = rows(reader, "/geometric/robot/base_link", "Transform3D:translation")
    for a, b, _, step in spans:
        if step["action"] == "move_base":
            assert np.allclose(np.ravel(value_at(base, b))[:2], [step["x"], step["y"]], atol=1e-6)


def test_state_changes_appear_at_their_times(demo):
    summary, reader, world, home = demo
    ends = {d["action"] + ("" if d["action"] != "move_base" else str(i)): b
            for i, (a, b, _, d) in enumerate(summary.step_spans)}
    starts = {d["action"]: a for a, b, _, d in summary.step_spans}
    micro = [(t, json.loads(v[0])) for t, v in rows(reader, "/semantic/labels/microwave", "state")]
    opened = ends["open"]
    assert starts["open"] < opened
    assert value_at(micro, opened - 0.01)["isOpen"] is False
    assert value_at(micro, opened)["isOpen"] is True
    assert value_at(micro, ends["close"] - 0.01)["isOpen"] is True
    assert value_at(micro, ends["close"])["isOpen"] is False
    assert value_at(micro, ends["toggle_on"] - 0.01)["isToggledOn"] is False
    assert value_at(micro, ends["toggle_on"])["isToggledOn"] is True
    colors = rows(reader, "/semantic/labels/microwave", "state_color")
    assert value_at(colors, opened - 0.01) == ["closed"] and value_at(colors, opened) == ["open"]
    assert value_at(colors, ends["toggle_on"]) == ["on"]
    labels = rows(reader, "/semantic/labels/microwave", "Points3D:labels")
    assert value_at(labels, opened) == ["microwave · open"] and value_at(labels, ends["toggle_on"]) == ["microwave · on"]
    cup = [(t, json.loads(v[0])) for t, v in rows(reader, "/semantic/labels/cup", "state")]
    assert value_at(cup, ends["pick"] - 0.01)["isPickedUp"] is False
    assert value_at(cup, ends["pick"])["isPickedUp"] is True
    assert value_at(cup, ends["place"])["isPickedUp"] is False
    assert value_at(cup, ends["toggle_on"] - 0.01)["temperature"] == "RoomTemp"
    assert value_at(cup, ends["toggle_on"])["temperature"] == "Hot"
    # while held, the cup's box is beside the palm (within 0.1 m of the grasp frame), and it rides the second drive
    hand = rows(reader, "/physical/ee_path", "Points3D:positions")
    box = rows(reader, "/geometric/objects/cup", "Transform3D:translation")
    for t in (summary.contact_time + 1.0, ends["pick"]):
        assert np.linalg.norm(np.ravel(value_at(box, t)) - np.ravel(value_at(hand, t))) < 0.1
    drive2 = [t for t, _ in box if ends["pick"] < t < ends["move_base3"]]
    assert len(drive2) > 10


def test_cup_ends_inside_the_microwave(demo):
    """At the end of the timeline the cup is inside the microwave — box, label, arrow and map — as simulate says."""
    summary, reader, world, home = demo
    sim = simulate(world, home, Planner(world).feasibility(home, "heat", "cup"))
    after = sim.get("cup")
    assert after.relations.inside == "microwave" and after.state["temperature"] == "Hot"
    end = summary.end_time
    placed = next(b for a, b, _, d in summary.step_spans if d["action"] == "place")
    inside = rows(reader, "/semantic/relations/inside", "Arrows3D:labels")
    assert "cup inside microwave" in value_at(inside, end)
    assert "cup inside microwave" in value_at(inside, placed)
    assert "cup inside microwave" not in value_at(inside, placed - 0.01)
    assert value_at(rows(reader, "/semantic/labels/cup", "inside"), end) == ["microwave"]
    assert value_at(rows(reader, "/semantic/labels/cup", "Points3D:labels"), end) == ["cup · hot"]
    box = rows(reader, "/geometric/objects/cup", "Transform3D:translation")
    centre = [after.pose.x, after.pose.y, after.pose.z + 0.5 * after.size.z]
    assert np.allclose(np.ravel(value_at(box, end)), centre, atol=1e-4)
    text = value_at(rows(reader, "/semantic/map", "TextDocument:text"), end)[0]
    assert "| cup | Cup | in microwave |" in text
    # the recording's final states are simulate's
    for oid in ("cup", "microwave", "tiago"):
        got = json.loads(value_at(rows(reader, f"/semantic/labels/{oid}", "state"), end)[0])
        assert got == sim.get(oid).state, oid


def test_infeasible_task_is_logged_with_its_reason(tmp_path):
    world = World.open(None)
    home = world.load_bundled_scene("paper_lab")
    out = tmp_path / "infeasible.rrd"
    summary = record_demo(world, home, out, task=("heat", "pot"))
    world.close()
    assert summary.feasible is False and "infeasible" in summary.plan_skipped
    log = [v[0] for _, v in rows(RrdReader(str(out)), "/semantic/plan", "TextLog:text")]
    assert any(line.startswith("heat(pot) is infeasible: ") and summary.feasibility_reason in line for line in log)
    assert summary.grasp_ok  # the recording still shows the cup grasp
    assert [s.split("(")[0] for _, s in summary.plan_steps] == ["move_base", "pick"]


def test_demo_does_not_change_the_world(demo):
    _, _, world, home = demo
    assert world.get(home, "microwave").state["isOpen"] is False
    assert world.get(home, "cup").pose.x == pytest.approx(3.34)


def test_rrd_verify_passes(demo):
    summary, *_ = demo
    cli = Path(sys.executable).parent / "rerun"
    res = subprocess.run([str(cli), "rrd", "verify", str(summary.path)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr


def test_collisions_are_highlighted_with_the_links_involved(tmp_path):
    """A real collision (a box through the forearm) logged at /physical/contacts with the pair's names."""
    from kinematics.collision import CollisionScene, WorldObstacle
    from kinematics.robot import TiagoModel, world_T_base

    from semantic_twin.viz.physical import log_contacts
    from semantic_twin.viz.robot import RobotView

    robot = TiagoModel()
    q = robot.mid_configuration()
    w_T_b = world_T_base(0.0, 0.0, 0.0)
    forearm = robot.fk(q, "arm_4_link")
    scene = CollisionScene(robot, w_T_b, (WorldObstacle("shelf", forearm, (0.3, 0.3, 0.3)),))
    report = scene.check(q)
    assert report.in_collision
    view = RobotView(robot)
    t, _ = view.link_poses(robot.full_configuration(q), w_T_b)
    rec = rr.RecordingStream("test", recording_id="contacts")
    rec.set_log_time_enabled(False)
    path = tmp_path / "contacts.rrd"
    rec.save(str(path))
    paths.set_time(rec, 1.0)
    log_contacts(rec, report.contacts, dict(zip(view.links, t)))
    paths.set_time(rec, 2.0)
    log_contacts(rec, [], {})
    rec.disconnect()
    reader = RrdReader(str(path))
    labels = rows(reader, paths.CONTACTS, "Points3D:labels")
    assert labels[0][0] == 1.0
    assert any("arm_4_link with shelf" in s for s in labels[0][1])
    assert rows(reader, paths.CONTACTS + "/log", "TextLog:text")
