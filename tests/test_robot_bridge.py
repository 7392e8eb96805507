"""The ROS 1 bridge on a real rosmaster: commands from the twin reach the simulated TIAGo, and the bridge
says in its log when the twin or the master goes away and comes back."""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import httpx
from api_fixtures import AUTH, TOKEN, UvicornThread, stop
from ros import TESTS, Master

from api.app import create_app
from robot_link.tiago import tiago_urdf
from semantic_twin.world import World

BASE = "/homes/paper_lab/robots/tiago/commands"


def wait_for(what: Callable[[], bool], timeout_s: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not what():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def bridge_to(rosmaster: Master, url: str, log: Path) -> subprocess.Popen:
    """The bridge node for the paper lab's robot on the twin at `url`, logging to `log`."""
    return rosmaster.node("bridge_node", ["--twin", url, "--token", TOKEN, "--home", "paper_lab"], log)


def send_arm_to(url: str, position: float) -> str:
    """Queue an arm_1 trajectory to `position` on the twin; the command's id."""
    r = httpx.post(url + BASE, headers=AUTH, json={"kind": "arm_trajectory", "trajectory": {
        "joint_names": ["arm_1_joint"], "points": [{"positions": [position], "time_from_start": 0.5}]}})
    return r.json()["id"]


def twin_on(world: World, port: int) -> UvicornThread:
    server = UvicornThread(create_app(world, token=TOKEN))
    server.server.config.port, server.port, server.url = port, port, f"http://127.0.0.1:{port}"
    return server


def test_bridge_publishes_twin_commands_and_reconnects(rosmaster: Master, tmp_path: Path, ontology) -> None:  # type: ignore[no-untyped-def]
    world = World.open(None, ontology=ontology)
    world.load_bundled_scene("paper_lab")
    server = UvicornThread(create_app(world, token=TOKEN)).__enter__()
    port = server.port
    log = tmp_path / "bridge.log"
    sim = rosmaster.node("sim_node", ["--urdf", str(tiago_urdf()), "--speed", "4"], tmp_path / "sim.log")
    bridge = bridge_to(rosmaster, server.url, log)
    try:
        assert wait_for(lambda: "bridging robot tiago" in log.read_text()), log.read_text()
        cid = send_arm_to(server.url, 1.25)
        assert wait_for(lambda: httpx.get(f"{server.url}{BASE}/{cid}").json()["status"] != "queued")
        probe = rosmaster.script(TESTS / "rosnodes" / "joint_probe.py", ["arm_1_joint", "1.25", "10"])
        assert probe.returncode == 0, probe.stderr[-2000:]
        assert abs(json.loads(probe.stdout)["value"] - 1.25) < 1e-6

        server.__exit__()  # the twin goes away ...
        assert wait_for(lambda: "unreachable" in log.read_text()), log.read_text()
        server = twin_on(world, port).__enter__()  # ... and comes back on the same address
        assert wait_for(lambda: "reachable again" in log.read_text()), log.read_text()

        rosmaster.stop()  # the master goes away ...
        assert wait_for(lambda: "went away" in log.read_text()), log.read_text()
        rosmaster.start()  # ... and comes back: the bridge registers again
        assert wait_for(lambda: "restarting the node to register again" in log.read_text()), log.read_text()
        assert wait_for(lambda: log.read_text().count("bridging robot tiago") == 2), log.read_text()
    finally:
        stop(bridge)
        stop(sim)
        server.__exit__()
        world.close()
        print(log.read_text())


def test_a_command_nothing_subscribes_to_is_failed_not_lost(rosmaster: Master, tmp_path: Path, ontology) -> None:  # type: ignore[no-untyped-def]
    """With no controller on the topic, ROS 1 would drop the message: the bridge fails the command, naming the topic."""
    world = World.open(None, ontology=ontology)
    world.load_bundled_scene("paper_lab")
    server = UvicornThread(create_app(world, token=TOKEN)).__enter__()
    log = tmp_path / "bridge.log"
    bridge = bridge_to(rosmaster, server.url, log)
    try:
        assert wait_for(lambda: "bridging robot tiago" in log.read_text()), log.read_text()
        cid = send_arm_to(server.url, 1.25)
        assert wait_for(lambda: httpx.get(f"{server.url}{BASE}/{cid}").json()["status"] == "failed"), log.read_text()
        detail = json.dumps(httpx.get(f"{server.url}{BASE}/{cid}").json())
        assert "nothing subscribes" in detail and "arm_controller" in detail, detail
    finally:
        stop(bridge)
        server.__exit__()
        world.close()
