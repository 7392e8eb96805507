"""Bags written by rosbags in all three formats (ROS 1 .bag, ROS 2 .mcap and .db3) replay through the
bridge's state assembly with the bag's timestamps."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from robot_link.bag import BagError, bag_paths, replay
from robot_link.record import record
from robot_link.sim import Pose2D, SimTiago
from robot_link.tiago import ARM_JOINTS, tiago_urdf, urdf_limits

START = 1_700_000_000.0


def drive(sim: SimTiago, t: float) -> None:
    if t == 0.0:
        sim.move_base(Pose2D(2.0, 2.5, 0.5))
        sim.follow(ARM_JOINTS[:1], [{"positions": [1.5], "time_from_start": 1.0}])


@pytest.mark.parametrize("name", ["run.bag", "run.mcap", "run.db3"])
def test_recorded_bag_replays_with_bag_times(tmp_path: Path, name: str) -> None:
    sim = SimTiago.at(urdf_limits(tiago_urdf()), Pose2D(1.0, 2.0, 0.0))
    n = record(tmp_path / name, sim, 3.0, start_s=START, script=drive)
    assert n == 300 + 150 * 2 + 3  # joint states, odometry + tf, AMCL
    path = tmp_path / name if name.endswith(".bag") else next((tmp_path / "run").glob(f"*{Path(name).suffix}"))
    states: list[dict] = []
    stats = replay(path, states.append, rate=None)
    # one state per joint state, from the first AMCL pose on (the first joint state comes before it)
    assert stats.messages == n and stats.states == len(states) == 299
    times = [s["time"] for s in states]
    assert times == sorted(times) and times[0] >= START and math.isclose(times[-1], START + 3.0, abs_tol=1e-6)
    last = states[-1]
    assert last["joints"]["arm_1_joint"] == pytest.approx(1.5)
    assert (last["base"]["x"], last["base"]["y"], last["base"]["yaw"]) == pytest.approx(
        (sim.map_T_base.x, sim.map_T_base.y, sim.map_T_base.yaw), abs=1e-6)


def test_replay_at_most_hz_keeps_the_last_state(tmp_path: Path) -> None:
    sim = SimTiago.at(urdf_limits(tiago_urdf()), Pose2D(1.0, 2.0, 0.0))
    record(tmp_path / "run.bag", sim, 3.0, start_s=START, script=drive)
    every: list[dict] = []
    replay(tmp_path / "run.bag", every.append, rate=None)
    some: list[dict] = []
    replay(tmp_path / "run.bag", some.append, rate=None, max_hz=10.0)
    times = [s["time"] for s in some]
    assert len(some) == 31 and all(b - a >= 0.1 - 1e-4 for a, b in zip(times[:-2], times[1:-1]))
    assert some[-1] == every[-1]


def test_replay_paces_to_the_rate(tmp_path: Path) -> None:
    sim = SimTiago.at(urdf_limits(tiago_urdf()), Pose2D(0.0, 0.0, 0.0))
    record(tmp_path / "short.bag", sim, 1.0, start_s=START)
    stats = replay(tmp_path / "short.bag", lambda s: None, rate=4.0)
    assert stats.wall_s >= (stats.bag_end - stats.bag_start) / 4.0  # never ahead of 4× real time


def test_unreadable_recordings_are_refused(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such recording"):
        bag_paths(tmp_path / "missing.bag")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match="not a ROS 1 .bag"):
        bag_paths(tmp_path / "notes.txt")
    (tmp_path / "broken.bag").write_bytes(b"#ROSBAG V2.0\ngarbage")
    with pytest.raises(BagError, match="cannot read"):
        replay(tmp_path / "broken.bag", lambda s: None, rate=None)
