"""Robot state messages against TIAGo's URDF limits, and the body's FK-posed part boxes."""

from __future__ import annotations

import math

import pytest

from kinematics.grasp_poses import BasePose
from kinematics.robot import TiagoModel
from semantic_twin.errors import InvalidRobotStateError, InvalidTimeError
from semantic_twin.objects import Pose, Size
from semantic_twin.robot_body import RobotBody, grasp_point_in, hand_closure, object_frame, planar_pose
from semantic_twin.robot_state import JointTable, RobotState, parse_message
from semantic_twin.times import parse_time, rfc3339


@pytest.fixture(scope="module")
def tiago() -> TiagoModel:
    return TiagoModel()


@pytest.fixture(scope="module")
def table(tiago: TiagoModel) -> JointTable:
    return JointTable.of(tiago)


def test_the_table_holds_arm_torso_head_and_hand_joints(table: JointTable) -> None:
    names = set(table.specs)
    assert {f"arm_{i}_joint" for i in range(1, 8)} <= names
    assert {"torso_lift_joint", "head_1_joint", "head_2_joint", "hand_index_joint", "hand_thumb_joint"} <= names
    assert table.specs["torso_lift_joint"].unit == "m" and table.specs["torso_lift_joint"].upper == pytest.approx(0.35)
    assert table.specs["wheel_left_joint"].lower is None  # continuous


@pytest.mark.parametrize("joints, words", [
    ({"arm_1_joint": 3.0}, ["arm_1_joint", "2.74889357189", "[0.0,"]),
    ({"torso_lift_joint": 0.5}, ["torso_lift_joint", "0.35", "m"]),
    ({"arm_9_joint": 0.0}, ["unknown joint", "arm_9_joint"]),
    ({"arm_2_joint": math.nan}, ["arm_2_joint", "finite"]),
    ({"arm_2_joint": "0.1"}, ["arm_2_joint", "number"]),
])
def test_bad_joints_are_refused_naming_the_joint_and_its_limit(table: JointTable, joints: dict, words: list[str]) -> None:
    with pytest.raises(InvalidRobotStateError) as info:
        parse_message({"joints": joints}, table)
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("body", [
    {"base": {"x": math.inf}}, {"base": {"z": 1.0}}, {"base": {"x": 5000.0}}, {"time": "yesterday"},
    {"joint": {}}, [1, 2], {"joints": [1]},
])
def test_malformed_messages_are_refused(table: JointTable, body: object) -> None:
    with pytest.raises(InvalidRobotStateError):
        parse_message(body, table)


def test_a_partial_update_merges_and_time_may_not_go_back(table: JointTable) -> None:
    current = RobotState("tiago", 100.0, table.defaults(), BasePose(1.0, 2.0, 0.0))
    up = parse_message({"time": "1970-01-01T00:01:50Z", "joints": {"arm_1_joint": 0.5}, "base": {"yaw": 7.0}}, table)
    new = up.applied_to(current, now=0.0)
    assert new.time == 110.0 and new.joints["arm_1_joint"] == 0.5 and new.joints["arm_2_joint"] == current.joints["arm_2_joint"]
    assert (new.base.x, new.base.y) == (1.0, 2.0) and new.base.yaw == pytest.approx(7.0 - 2 * math.pi)
    assert parse_message({}, table).applied_to(current, now=50.0).time == 100.0  # no time: now, never earlier
    with pytest.raises(InvalidRobotStateError, match="before the robot's current state time"):
        parse_message({"time": 99.0}, table).applied_to(current, now=0.0)
    assert RobotState.from_dict(new.as_dict()) == new


def test_times_parse_rfc3339_and_epoch() -> None:
    assert parse_time("2026-12-15T20:30:00Z") == parse_time(1797366600) == parse_time("1797366600.0")
    assert parse_time(rfc3339(1797366600.25)) == 1797366600.25
    for bad in ("2026-12-15T20:30:00", "soon", True, -1.0, 1e12, math.nan):
        with pytest.raises(InvalidTimeError):
            parse_time(bad)


def test_part_boxes_follow_the_arm_and_the_base(tiago: TiagoModel, table: JointTable) -> None:
    body = RobotBody(tiago)
    assert {"base", "torso", "hand", "head"} | {f"arm_{i}" for i in range(1, 8)} <= set(body.parts)
    q = table.defaults()
    boxes, grasp = body.pose(q, BasePose(0.0, 0.0, 0.0))
    # Raising the torso lifts the arm and the hand by the same amount; the base stays.
    lifted, grasp_up = body.pose({**q, "torso_lift_joint": 0.3}, BasePose(0.0, 0.0, 0.0))
    assert lifted["hand"][0].z - boxes["hand"][0].z == pytest.approx(0.3, abs=1e-6)
    assert lifted["base"] == boxes["base"]
    assert grasp_up.translation[2] - grasp.translation[2] == pytest.approx(0.3, abs=1e-6)
    # Turning the shoulder moves the hand; moving the base moves every part.
    turned, _ = body.pose({**q, "arm_1_joint": 1.5}, BasePose(0.0, 0.0, 0.0))
    assert math.dist((turned["hand"][0].x, turned["hand"][0].y), (boxes["hand"][0].x, boxes["hand"][0].y)) > 0.3
    moved, _ = body.pose(q, BasePose(2.0, 0.0, 0.0))
    assert all(moved[p][0].x - boxes[p][0].x == pytest.approx(2.0) for p in body.parts)
    # The grasp point lies in front of the palm, inside the hand's box.
    hand_pose, hand_size = boxes["hand"]
    assert abs(grasp.translation[0] - hand_pose.x) <= hand_size.x / 2


def test_hand_closure_and_the_grasp_point(tiago: TiagoModel) -> None:
    assert hand_closure({}, tiago) == 0.0
    closed = {n: tiago.full_model.upperPositionLimit[tiago.full_model.joints[tiago.full_model.getJointId(n)].idx_q]
              for n in ("hand_index_joint", "hand_mrl_joint", "hand_thumb_joint")}
    assert hand_closure(closed, tiago) == 1.0
    cup = Pose(1.0, 2.0, 0.75, 0.3)
    frame = object_frame(cup)
    assert planar_pose(frame) == cup
    centre = object_frame(Pose(1.0, 2.0, 0.80, 0.0))
    assert grasp_point_in(centre, cup, Size(0.08, 0.08, 0.1))
    assert not grasp_point_in(object_frame(Pose(1.2, 2.0, 0.8)), cup, Size(0.08, 0.08, 0.1))
