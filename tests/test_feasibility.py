"""Task feasibility on the paper lab: checks with reasons, plans, base-pose proposals, simulation (issue 5)."""

from __future__ import annotations

import math

import pytest

from semantic_twin.errors import UnknownObjectError
from semantic_twin.tasks import (PAYLOAD_KG, FeasibilityError, PlanConflictError, Planner, Reach, TaskRequest,
                                 UnknownActionError, simulate)
from semantic_twin.world import World

HOME = "paper_lab"
NEAR_TABLE2 = {"x": 3.34, "y": -2.45, "z": 0.0, "yaw": -math.pi / 2}  # 0.8 m from the cup, facing table2


@pytest.fixture(scope="module")
def lab(ontology) -> World:
    w = World.open(None, ontology=ontology)
    w.load_bundled_scene("paper_lab")
    return w


@pytest.fixture(scope="module")
def planner(lab) -> Planner:
    return Planner(lab)


def fork_with(lab: World, **updates) -> World:
    w = lab.fork(HOME)
    for oid, kw in updates.items():
        w.update(HOME, oid, **kw)
    return w


def manipulation(result) -> list[tuple]:
    return [(s.action, s.object, s.args.get("receptacle")) for s in result.plan if s.action != "move_base"]


# --- the six -----------------------------------------------------------------------------
def test_cup_grasp_feasible_from_a_base_pose_near_its_table(lab):
    w = fork_with(lab, tiago={"pose": NEAR_TABLE2})
    r = Planner(w).feasibility(HOME, "pick", "cup", allow_base_motion=False)
    assert r.feasible, r.reason
    assert [s.action for s in r.plan] == ["pick"]
    grasp = r.check("kinematic.grasp")
    assert grasp.passed and "collision-free" in grasp.reason and grasp.data["ik_error_mm"] <= 1.0
    assert r.check("physical.payload").passed and r.check("functional.pickable").passed


def test_heat_cup_of_water_plans_open_pick_place_close_toggle(planner):
    r = planner.feasibility(HOME, "heat", "cup")
    assert r.feasible, r.reason
    assert manipulation(r) == [("open", "microwave", None), ("pick", "cup", None), ("place", "cup", "microwave"),
                               ("close", "microwave", None), ("toggle_on", "microwave", None)]
    assert r.chosen["appliance"].id == "microwave" and "Microwave" in r.chosen["appliance"].reason
    place = next(s for s in r.plan if s.action == "place")
    assert place.args["relation"] == "inside"
    # every step before the pick is reachable from where the robot stands at that moment
    assert all(c.passed for c in r.checks if c.blocking)
    assert {c.kind for c in r.checks} == {"functional", "state", "physical", "kinematic"}


def test_metal_pot_in_microwave_is_infeasible_naming_the_rule(planner):
    r = planner.feasibility(HOME, "heat", "pot", appliance="microwave")
    assert not r.feasible and r.plan == ()
    assert r.failed.name == "functional.appliance"
    assert "rule Microwave" in r.reason and "Metal" in r.reason
    # without naming the appliance, the answer lists why each heater refuses
    r2 = planner.feasibility(HOME, "heat", "pot")
    assert not r2.feasible and "microwave: rule Microwave: no Metal objects" in r2.reason


def test_cup_across_the_room_needs_the_proposed_base_pose(lab, planner):
    r = planner.feasibility(HOME, "pick", "cup", allow_base_motion=False)
    assert not r.feasible
    assert r.failed.name == "kinematic.grasp" and "from the current base pose" in r.failed.reason
    assert "m from the shoulder" in r.failed.reason
    proposal = r.proposed_base_pose
    assert proposal is not None
    # the proposed base pose makes it feasible, with no base motion
    w = fork_with(lab, tiago={"pose": {"x": proposal["x"], "y": proposal["y"], "z": 0.0, "yaw": proposal["yaw"]}})
    r2 = Planner(w).feasibility(HOME, "pick", "cup", allow_base_motion=False)
    assert r2.feasible, r2.reason
    # with base motion allowed, the plan moves there first (the footprint clears table2 and the room walls)
    r3 = planner.feasibility(HOME, "pick", "cup")
    assert r3.feasible and [s.action for s in r3.plan] == ["move_base", "pick"]
    assert r3.base_pose == proposal
    assert not r3.check("kinematic.grasp@current_base").blocking
    table_edge_y = -3.47 + 0.35
    assert proposal["y"] > table_edge_y + 0.27


def test_heavier_than_payload_is_refused_with_the_numbers(lab):
    w = fork_with(lab, pot={"mass_kg": 4.5})
    r = Planner(w).feasibility(HOME, "pick", "pot")
    assert not r.feasible and r.failed.name == "physical.payload"
    assert "4.50 kg" in r.reason and f"{PAYLOAD_KG:.2f} kg" in r.reason
    assert r.failed.data == {"mass_kg": 4.5, "payload_kg": PAYLOAD_KG}


def test_unknown_objects_and_actions_raise_typed_errors(planner):
    with pytest.raises(UnknownObjectError):
        planner.feasibility(HOME, "pick", "unicorn")
    with pytest.raises(UnknownObjectError):
        planner.feasibility(HOME, "heat", "cup", appliance="ghost")
    with pytest.raises(UnknownActionError):
        planner.feasibility(HOME, "juggle", "cup")
    with pytest.raises(UnknownActionError):
        planner.feasibility(HOME, "pick", "cup", tool="knife")
    with pytest.raises(FeasibilityError):
        TaskRequest("place", "cup")


# --- state checks ----------------------------------------------------------------------------------
def test_closed_fridge_adds_an_open_step(planner):
    r = planner.feasibility(HOME, "pick", "milk")
    assert r.feasible, r.reason
    acts = manipulation(r)
    # one arm: the fridge is opened before the pick (and stays open: the hand holds the milk)
    assert acts.index(("open", "fridge", None)) < acts.index(("pick", "milk", None))
    assert r.check("state.open_first").passed and ("close", "fridge", None) not in acts


def test_milk_carton_into_the_microwave_is_refused(planner):
    """With the carton, the hand is 0.214 m tall inside a 0.217 m cavity: no checked placement gets it in."""
    r = planner.feasibility(HOME, "heat", "milk")
    assert not r.feasible and r.failed.name == "kinematic.place"
    assert "no base pose works" in r.reason and "collision" in r.failed.data["search"]["last_reason"]
    assert r.check("kinematic.grasp").passed  # the milk itself was picked out of the fridge


def test_already_hot_already_sliced_and_occupied(lab):
    w = fork_with(lab, cup={"state": {"temperature": "Hot"}}, bread={"state": {"isSliced": True}})
    p = Planner(w)
    hot = p.feasibility(HOME, "heat", "cup")
    assert not hot.feasible and hot.failed.name == "state.temperature" and "already Hot" in hot.reason
    sliced = p.feasibility(HOME, "slice", "bread")
    assert not sliced.feasible and sliced.failed.name == "state.sliced"
    # something already in the microwave
    w.update(HOME, "apple", pose={"x": 4.05, "y": -1.63, "z": 0.7965, "yaw": 0.0})
    assert w.get(HOME, "apple").relations.inside == "microwave"
    busy = p.feasibility(HOME, "heat", "mug")
    assert not busy.feasible and busy.failed.name == "state.free_space" and "apple" in busy.reason


def test_does_not_fit_and_already_open(planner):
    r = planner.feasibility(HOME, "place", "bowl", receptacle="cup")
    assert not r.feasible and r.failed.name == "physical.fits" and "does not fit" in r.reason
    r2 = planner.feasibility(HOME, "close", "microwave")
    assert not r2.feasible and "already closed" in r2.reason


def test_slice_bread_chooses_the_knife_and_puts_it_back(planner):
    r = planner.feasibility(HOME, "slice", "bread")
    assert r.feasible, r.reason
    assert r.chosen["tool"].id == "knife"
    assert manipulation(r) == [("pick", "knife", None), ("slice", "bread", None), ("place", "knife", "table2")]


def test_fill_bowl_pours_from_the_cup(planner):
    r = planner.feasibility(HOME, "fill", "bowl")
    assert r.chosen["source"].id == "cup" and "Water" in r.chosen["source"].reason
    assert r.feasible, r.reason
    assert [a for a, _, _ in manipulation(r)] == ["pick", "pour", "place"]


def test_not_pickable_and_tomato_in_fridge_cannot_be_sliced(planner):
    r = planner.feasibility(HOME, "pick", "table1")
    assert not r.feasible and r.failed.name == "functional.pickable"
    r2 = planner.feasibility(HOME, "slice", "tomato")
    assert not r2.feasible and "inside fridge" in r2.reason


# --- simulation --------------------------------------------------------------------------------------
def test_simulate_heat_cup_leaves_the_live_twin_alone_then_commits(lab):
    live = lab.fork(HOME)  # a private live twin for this test
    sim = simulate(live, HOME, TaskRequest("heat", "cup"))
    assert sim.applied
    after = sim.get("cup")
    assert after.state["temperature"] == "Hot" and after.relations.inside == "microwave"
    assert sim.get("microwave").state["isToggledOn"] is True and sim.get("microwave").state["isOpen"] is False
    assert sim.diff()["cup"]["relations"]["inside"][1] == "microwave"
    before = live.get(HOME, "cup")
    assert before.state["temperature"] != "Hot" and before.relations.on_top_of == "table2"
    sim.commit()
    now = live.get(HOME, "cup")
    assert now.state["temperature"] == "Hot" and now.relations.inside == "microwave"
    assert live.get(HOME, "tiago").pose == sim.get("tiago").pose
    with pytest.raises(PlanConflictError):
        sim.commit()


def test_commit_refuses_when_the_live_twin_changed(lab):
    live = lab.fork(HOME)
    sim = simulate(live, HOME, TaskRequest("heat", "cup"))
    live.update(HOME, "cup", state={"isDirty": True})
    with pytest.raises(PlanConflictError):
        sim.commit()
    assert live.get(HOME, "cup").relations.on_top_of == "table2"


def test_infeasible_simulation_changes_nothing(lab, planner):
    sim = simulate(lab, HOME, planner.feasibility(HOME, "heat", "pot"))
    assert not sim.applied and sim.diff() == {}
    with pytest.raises(PlanConflictError):
        sim.commit()


# --- one grasp path: the planner's kinematic checks are kinematics.grasp.plan_grasp --------------------
def test_grasp_check_is_plan_grasp(lab):
    from kinematics.grasp import plan_grasp
    from kinematics.grasp_poses import BasePose

    from semantic_twin.tasks import geometry as G
    from semantic_twin.tasks.reach import APPROACH_M, default_robot

    w = fork_with(lab, tiago={"pose": NEAR_TABLE2})
    r = Planner(w).feasibility(HOME, "pick", "cup", allow_base_motion=False)
    grasp = r.check("kinematic.grasp")
    assert r.feasible and grasp.passed
    assert "self and world" in grasp.reason and grasp.data["checked_configurations"] > 1
    objects = {o.id: o for o in w.objects(HOME)}
    base = BasePose(NEAR_TABLE2["x"], NEAR_TABLE2["y"], NEAR_TABLE2["yaw"])
    obstacles = G.obstacles(objects, {"tiago", "cup"}, (base.x, base.y))
    plan = plan_grasp(default_robot(), G.grasp_target(objects["cup"]), base, obstacles=obstacles,
                      approach_distance=APPROACH_M, time_budget_s=0.01)
    assert plan.ok and plan.candidate == grasp.data["candidate"]
    assert sorted(plan.obstacles_in_reach) == sorted(grasp.data["obstacles_in_reach"])
    assert "table2" in plan.obstacles_in_reach and plan.collision.checked_configurations > len(plan.trajectory)


def test_reach_has_no_mode_switch():
    with pytest.raises(TypeError):
        Reach(mode="fast")  # type: ignore[call-arg]


def test_heat_cup_motions_are_collision_free_at_5_mm(planner):
    """The cup grasp and the cup-into-microwave placement, as feasibility planned them, densely re-checked."""
    from dense import dense_verdict

    r = planner.feasibility(HOME, "heat", "cup")
    assert r.feasible, r.reason
    kinds = {r.plan[i].action: m for i, m in r.motions.items()}
    pick, place = kinds["pick"], kinds["place"]
    assert pick.kind == "grasp" and place.kind == "place" and pick.hold is not None
    walls = {o.name for o in place.segments[0].scene.obstacles}
    assert {"microwave.door", "microwave.wallz+"} <= walls and "microwave" not in walls
    for motion in (pick, place):
        for s in motion.segments:
            hit, _ = dense_verdict(s)
            assert not hit and not s.collision.in_collision, (motion.kind, s.name)
    # the object is part of the robot from the lift until the hand opens at the place
    assert [s.held for s in pick.segments][-2:] == ["cup", "cup"] and place.segments[-1].held is None
