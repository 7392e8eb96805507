"""The simulated TIAGo's core (no ROS) and the base pose the robot link reports (AMCL kept current by odometry)."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import pytest

from robot_link.pose import BaseTracker, quaternion_of
from robot_link.sim import CommandError, Pose2D, SimTiago
from robot_link.state import RobotState
from robot_link.tiago import ARM_JOINTS, BASE_LINEAR_M_S, HAND_JOINTS, tiago_urdf, urdf_limits

LIMITS = urdf_limits(tiago_urdf())


def run(sim: SimTiago, seconds: float) -> None:
    for _ in range(round(seconds * 100)):
        sim.step(0.01)


def test_trajectory_is_interpolated_within_limits_and_speeds() -> None:
    sim = SimTiago(LIMITS)
    start = sim.joints["arm_1_joint"]
    sim.follow(ARM_JOINTS, [{"positions": [2.7, 0, 0, 0, 0, 0, 5.0], "time_from_start": 0.1}])  # arm_7 over its limit
    trace = []
    while sim.moving:
        sim.step(0.01)
        trace.append(sim.joints["arm_1_joint"])
    # 0.1 s asked for, but arm_1 moves at most 2.7 rad/s: the controller stretches the segment
    assert len(trace) >= math.floor((2.7 - start) / 2.7 * 100)
    assert max(b - a for a, b in zip(trace, trace[1:])) <= 2.7 * 0.01 + 1e-9
    assert sim.joints["arm_7_joint"] == pytest.approx(LIMITS["arm_7_joint"].upper)


def test_base_drives_to_goal_at_tiago_speed_and_amcl_is_1hz_with_noise() -> None:
    sim = SimTiago.at(LIMITS, Pose2D(1.0, 2.0, 0.0), amcl_noise_m=0.02, seed=3)
    sim.move_base(Pose2D(3.0, 2.0, math.pi / 2))
    steps, amcl = 0, []
    while sim.moving:
        sim.step(0.01)
        if sim.amcl_due(steps):
            amcl.append(sim.amcl_pose())
        steps += 1
    assert steps >= 2.0 / BASE_LINEAR_M_S * 100
    here = sim.map_T_base
    assert math.hypot(here.x - 3.0, here.y - 2.0) < 0.011 and abs(here.yaw - math.pi / 2) < 0.011
    assert len(amcl) == math.ceil(steps / 100)
    assert any(abs(p.x - sim.map_T_base.x) > 1e-4 for p in amcl[-1:])  # noisy


def test_gripper_closes_and_bad_commands_are_refused() -> None:
    sim = SimTiago(LIMITS)
    sim.follow(HAND_JOINTS, [{"positions": [2.37, 2.37, 3.5], "time_from_start": 1.0}])
    run(sim, 3.0)
    assert [sim.joints[j] for j in HAND_JOINTS] == pytest.approx([2.37, 2.37, 3.5])
    before = dict(sim.joints)
    with pytest.raises(CommandError, match="unknown joint"):
        sim.follow(["nose_joint"], [{"positions": [0], "time_from_start": 1}])
    with pytest.raises(CommandError, match="must increase"):
        sim.follow(["arm_1_joint"], [{"positions": [1], "time_from_start": 1}, {"positions": [2], "time_from_start": 0.5}])
    with pytest.raises(CommandError, match="finite"):
        sim.follow(["arm_1_joint"], [{"positions": [math.nan], "time_from_start": 1}])
    assert sim.joints == before and not sim.moving


def _pose(p: Pose2D) -> NS:
    x, y, z, w = quaternion_of(p.yaw)
    return NS(position=NS(x=p.x, y=p.y, z=0.0), orientation=NS(x=x, y=y, z=z, w=w))


def _stamp(t: float) -> NS:
    return NS(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


def test_base_pose_is_amcl_kept_current_by_odometry() -> None:
    t = BaseTracker()
    t.on_odom(0.0, Pose2D(0.0, 0.0, 0.0))
    assert t.map_T_base is None  # odometry alone has no place in the map
    t.on_odom(1.0, Pose2D(1.0, 0.0, 0.0))
    t.on_amcl(1.0, Pose2D(5.0, 5.0, math.pi / 2))  # at odom (1, 0, 0) the robot is at (5, 5) facing +y
    t.on_odom(2.0, Pose2D(2.0, 0.0, 0.0))  # one more metre forward in odom
    p = t.map_T_base
    assert (p.x, p.y, p.yaw) == pytest.approx((5.0, 6.0, math.pi / 2))
    t.on_amcl(1.5, Pose2D(5.0, 5.6, math.pi / 2))  # a late AMCL pose anchors at the odometry of its own stamp
    assert (t.map_T_base.x, t.map_T_base.y) == pytest.approx((5.0, 6.6))


def test_robot_state_merges_topics_into_the_twin_message() -> None:
    s = RobotState()
    js = NS(header=NS(stamp=_stamp(10.0)), name=["arm_1_joint", "torso_lift_joint"], position=[0.5, 0.1])
    assert s.on("/joint_states", js) and s.message() is None  # no base pose yet
    s.on("/amcl_pose", NS(header=NS(stamp=_stamp(10.0)), pose=NS(pose=_pose(Pose2D(1.0, 2.0, 0.0)))))
    s.on("/mobile_base_controller/odom", NS(header=NS(stamp=_stamp(10.5)), pose=NS(pose=_pose(Pose2D(0.3, 0.0, 0.0)))))
    msg = s.message()
    assert msg["time"] == 10.5 and msg["joints"] == {"arm_1_joint": 0.5, "torso_lift_joint": 0.1}
    assert msg["base"] == pytest.approx({"x": 1.0, "y": 2.0, "yaw": 0.0})  # first odometry came after AMCL: no move
    assert not s.on("/unrelated", js)


def test_partial_sender_puts_what_changed_and_everything_after_a_failure() -> None:
    from robot_link.twin import TwinUnavailable, partial

    got: list[dict] = []
    fail = [False]

    def put(msg: dict) -> None:
        if fail[0]:
            raise TwinUnavailable("down")
        got.append(msg)
    send = partial(put)
    base = {"x": 1.0, "y": 2.0, "yaw": 0.0}
    send({"time": 1.0, "joints": {"a": 1.0, "b": 2.0}, "base": base})
    send({"time": 2.0, "joints": {"a": 1.5, "b": 2.0}, "base": base})
    fail[0] = True
    with pytest.raises(TwinUnavailable):
        send({"time": 3.0, "joints": {"a": 1.5, "b": 2.5}, "base": base})
    fail[0] = False
    send({"time": 4.0, "joints": {"a": 1.5, "b": 2.5}, "base": base})
    assert got == [{"time": 1.0, "joints": {"a": 1.0, "b": 2.0}, "base": base}, {"time": 2.0, "joints": {"a": 1.5}},
                   {"time": 4.0, "joints": {"a": 1.5, "b": 2.5}, "base": base}]


def test_the_simulated_arm_starts_at_the_planners_ready_posture() -> None:
    from kinematics.grasp_poses import READY_CONFIGURATION
    from robot_link.tiago import ARM_HOME

    assert ARM_HOME == READY_CONFIGURATION
