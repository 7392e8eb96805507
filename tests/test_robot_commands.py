"""Robot commands judged from the reported state: validation, queued → sent → done | failed | timed_out."""

from __future__ import annotations

import pytest

from semantic_twin.commands import HAND_JOINTS, HAND_POSTURES, CommandQueue, Sample
from semantic_twin.errors import InvalidCommandError, UnknownCommandError


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def arm(q: float, t: float = 1.0) -> dict:
    return {"kind": "arm_trajectory", "trajectory": {"joint_names": ["arm_1_joint"],
                                                     "points": [{"positions": [q], "time_from_start": t}]}}


def sample(clock: Clock, joints: dict | None = None, base: tuple = (0.0, 0.0, 0.0)) -> Sample:
    return Sample(clock.t, clock.t, joints or {}, base)


@pytest.mark.parametrize("body, match", [
    ({"kind": "dance"}, "unknown command kind"),
    ({"kind": "move_base", "goal": {"x": 1, "y": 2}}, "goal must be"),
    ({"kind": "move_base", "goal": {"x": 1, "y": 2, "yaw": float("nan")}}, "finite"),
    ({"kind": "gripper", "close": "yes"}, "close"),
    ({"kind": "gripper", "close": True, "speed": 2}, "unknown field"),
    ({"kind": "arm_trajectory", "trajectory": {"joint_names": ["a", "a"], "points": []}}, "distinct"),
    ({"kind": "arm_trajectory", "trajectory": {"joint_names": ["a"], "points": [{"positions": [1, 2], "time_from_start": 1}]}}, "needs 1"),
    ({"kind": "arm_trajectory", "trajectory": {"joint_names": ["a"], "points": [
        {"positions": [1], "time_from_start": 1}, {"positions": [2], "time_from_start": 1}]}}, "increase"),
    ({"kind": "move_base", "goal": {"x": 1, "y": 2, "yaw": 0}, "tolerance": {"joint": 0.1}}, "tolerance"),
])
def test_bad_commands_are_refused_and_queue_nothing(body: dict, match: str) -> None:
    q = CommandQueue()
    with pytest.raises(InvalidCommandError, match=match):
        q.submit("h", "tiago", body)
    assert q.of_robot("h", "tiago") == []


def test_trajectory_is_done_when_the_reported_state_reaches_it_after_its_duration() -> None:
    clock = Clock()
    q = CommandQueue(clock=clock)
    c = q.submit("h", "tiago", arm(1.0, t=2.0))
    assert c.status == "queued" and q.claim("h", "other")[0] == []
    sent, active = q.claim("h", "tiago")
    assert [x.id for x in sent] == [c.id] and active == [c.id] and c.status == "sent"
    clock.t += 1.0
    q.observe("h", "tiago", sample(clock, {"arm_1_joint": 1.0}))
    assert c.status == "sent"  # at the target, but before the trajectory's end: not judged yet
    clock.t += 1.5
    q.observe("h", "tiago", sample(clock, {"arm_1_joint": 0.95}))
    assert c.status == "sent"  # 0.05 rad off, tolerance 0.02
    q.observe("h", "tiago", sample(clock, {"arm_1_joint": 0.99}))
    assert c.status == "done" and "within tolerance" in c.reason and c.as_dict()["final_state"]["joints"] == {"arm_1_joint": 0.99}


def test_gripper_and_base_goal_with_stated_tolerance() -> None:
    clock = Clock()
    q = CommandQueue(clock=clock)
    g = q.submit("h", "r", {"kind": "gripper", "close": True})
    b = q.submit("h", "r", {"kind": "move_base", "goal": {"x": 2.0, "y": 1.0, "yaw": 0.0}, "tolerance": {"position_m": 0.1}})
    q.claim("h", "r")
    clock.t += 1.2
    hand = dict(zip(HAND_JOINTS, HAND_POSTURES[True]))
    q.observe("h", "r", sample(clock, hand, (1.93, 1.0, 0.01)))
    assert g.status == "done" and b.status == "sent"  # within tolerance, but still moving
    for _ in range(6):
        clock.t += 0.02
        q.observe("h", "r", sample(clock, hand, (1.9305, 1.0, 0.01)))
    assert b.status == "done" and b.tolerance["position_m"] == 0.1


def test_timeouts_silence_and_bridge_reports() -> None:
    clock = Clock()
    q = CommandQueue(clock=clock, stale_s=3.0)
    slow = q.submit("h", "r", arm(1.0, t=1.0) | {"timeout_s": 2.0})
    silent = q.submit("h", "r2", arm(1.0))
    reported = q.submit("h", "r3", arm(1.0))
    for r in ("r", "r2", "r3"):
        q.claim("h", r)
    for _ in range(5):  # robot r keeps reporting, off target
        clock.t += 0.5
        q.observe("h", "r", sample(clock, {"arm_1_joint": 0.2}))
    q.report("h", "r3", reported.id, "failed", "controller not running")
    clock.t += 1.0
    q.tick()
    assert slow.status == "timed_out" and "arm_1_joint 0.800" in slow.reason
    assert silent.status == "failed" and "no state from robot 'r2'" in silent.reason
    assert reported.status == "failed" and reported.reason == "robot side: controller not running"
    q.observe("h", "r", sample(clock, {"arm_1_joint": 1.0}))
    assert slow.status == "timed_out"  # terminal states stay
    with pytest.raises(InvalidCommandError):
        q.report("h", "r", slow.id, "done", "trust me")
    with pytest.raises(UnknownCommandError):
        q.get("h", "r2", slow.id)
