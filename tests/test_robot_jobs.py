"""Executing a task on the in-process simulated TIAGo: plan steps become commands, effects are committed
as the robot reports each step done, and the consistency report holds."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from robot_link.execute import execute
from semantic_twin.jobs import TaskRefusedError
from semantic_twin.tasks import TaskRequest
from semantic_twin.world import World


@pytest.fixture
def lab(ontology) -> Iterator[World]:  # type: ignore[no-untyped-def]
    w = World.open(None, ontology=ontology)
    w.load_bundled_scene("paper_lab")
    yield w
    w.close()


def test_heat_cup_runs_on_the_simulated_robot_and_commits_each_step(lab: World) -> None:
    committed: list[set[str]] = []
    lab.add_listener(lambda home, changes: committed.append(set(changes)))
    ex = execute(lab, "paper_lab", TaskRequest("heat", "cup"))
    job = ex.runner.as_dict(ex.job)
    assert job["status"] == "done", job["reason"]
    assert [s["action"] for s in job["steps"]] == ["open", "move_base", "pick", "move_base", "place", "close", "toggle_on"]
    assert all(s["status"] == "done" for s in job["steps"])
    kinds = [[c["kind"] for c in s["commands"]] for s in job["steps"]]
    assert kinds[2] == ["arm_trajectory", "gripper"] and kinds[1] == ["move_base"]
    assert all(c["status"] == "done" for s in job["steps"] for c in s["commands"])
    assert len(committed) == 7 and "microwave" in committed[0] and "tiago" in committed[1]  # one write per step
    cup, mw = lab.get("paper_lab", "cup"), lab.get("paper_lab", "microwave")
    assert cup.relations.inside == "microwave" and cup.state["temperature"] == "Hot" and not cup.state["isPickedUp"]
    assert mw.state["isOpen"] is False and mw.state["isToggledOn"] is True
    report = ex.runner.consistency(ex.job.id)
    assert report["within_tolerance"], report["violations"]
    assert len(report["trajectories"]) == 5 and len(report["base"]) == 2
    assert all(e["max"] < 0.01 for t in report["trajectories"] for e in t["joints"].values())


def test_pick_step_commits_held_only_after_the_hand_closed(lab: World) -> None:
    seen: list[tuple[bool, float]] = []

    def watch(state: dict) -> None:
        seen.append((lab.get("paper_lab", "cup").state.get("isPickedUp") is True, state["joints"]["hand_mrl_joint"]))
    ex = execute(lab, "paper_lab", TaskRequest("pick", "cup"), on_state=watch)
    assert ex.job.status == "done" and lab.get("paper_lab", "cup").state["isPickedUp"] is True
    assert not any(held for held, _ in seen)  # not held while the arm moved and the hand closed
    assert seen[-1][1] > 3.45  # the last report before the commit: the hand closed (3.5 rad)


def test_infeasible_task_is_refused_with_the_feasibility_reason(lab: World) -> None:
    with pytest.raises(TaskRefusedError, match="infeasible: .*pot"):
        execute(lab, "paper_lab", TaskRequest("heat", "pot", appliance="microwave"))


def test_the_demo_executes_heat_cup(capsys: pytest.CaptureFixture[str], tmp_path) -> None:  # type: ignore[no-untyped-def]
    from semantic_twin.app.cli import main

    assert main(["demo", "--no-rrd", "--data", str(tmp_path / "data")]) == 0
    out = capsys.readouterr().out
    assert "Executed heat(cup) on the simulated TIAGo: done (all 7 steps done)" in out
    assert "consistency: within tolerance" in out
