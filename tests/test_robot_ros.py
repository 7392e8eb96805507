"""The simulated TIAGo as a ROS 1 node on a real rosmaster (127.0.0.1): what it publishes, what it obeys."""

from __future__ import annotations

import json
import math
from pathlib import Path

from api_fixtures import stop
from ros import TESTS, Master

from robot_link.tiago import tiago_urdf


def test_sim_node_publishes_like_tiago_and_follows_commands(rosmaster: Master, tmp_path: Path) -> None:
    sim = rosmaster.node("sim_node", ["--urdf", str(tiago_urdf()), "--x", "1.0", "--y", "2.0", "--speed", "4"],
                         tmp_path / "sim.log")
    try:
        out = rosmaster.script(TESTS / "rosnodes" / "drive_sim.py", ["1.5", "2.5", "2.5"])
    finally:
        stop(sim)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    seen = got["seen"]
    assert seen["joint_states"] > 100 and seen["odom"] > 50 and seen["amcl"] >= 1
    assert {"odom->base_footprint", "map->odom"} <= set(seen["tf_frames"])
    j = got["joints"]
    assert math.isclose(j["arm_1_joint"], 1.0, abs_tol=1e-6) and math.isclose(j["arm_3_joint"], -1.0, abs_tol=1e-6)
    assert math.isclose(j["arm_7_joint"], 2.09439510239, abs_tol=1e-6)  # clamped to the URDF limit
    assert math.isclose(j["hand_mrl_joint"], 3.0, abs_tol=1e-6)
    x, y, yaw, frame = got["amcl"]
    assert frame == "map" and math.hypot(x - 1.5, y - 2.5) < 0.02 and abs(yaw - 0.5) < 0.02
