"""End to end on real middleware (127.0.0.1): the twin's API, the ROS 1 bridge and the simulated TIAGo on a
real rosmaster execute heat(cup); killing the bridge or the master mid-job fails the job clearly."""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from api_fixtures import AUTH, TOKEN, UvicornThread, stop
from ros import Master

from api.app import create_app
from robot_link.tiago import tiago_urdf
from semantic_twin.world import World

# Transitional: these run against the live-twin state API (issue 11) once it is merged.
pytestmark = pytest.mark.skipif(not hasattr(World, "set_robot_state"), reason="needs the live-twin state API (issue 11)")

HOME = "paper_lab"


@dataclass
class Link:
    url: str
    world: World
    master: Master
    sim: object
    bridge: object
    logs: Path

    def job(self, jid: str) -> dict:
        return httpx.get(f"{self.url}/tasks/jobs/{jid}", timeout=10).json()

    def wait_job(self, jid: str, until, timeout_s: float = 120.0) -> dict:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + timeout_s
        while True:
            j = self.job(jid)
            if until(j) or time.monotonic() > deadline:
                return j
            time.sleep(0.1)


@pytest.fixture
def link(rosmaster: Master, tmp_path: Path, ontology) -> Iterator[Link]:  # type: ignore[no-untyped-def]
    world = World.open(None, ontology=ontology)
    world.load_bundled_scene(HOME)
    p = world.get(HOME, "tiago").pose
    with UvicornThread(create_app(world, token=TOKEN)) as server:
        sim = rosmaster.node("sim_node", ["--urdf", str(tiago_urdf()), "--x", str(p.x), "--y", str(p.y),
                                          "--yaw", str(p.yaw)], tmp_path / "sim.log")
        bridge = rosmaster.node("bridge_node", ["--twin", server.url, "--token", TOKEN, "--home", HOME,
                                                "--robot", "tiago"], tmp_path / "bridge.log")
        deadline = time.monotonic() + 30
        while httpx.get(f"{server.url}/homes/{HOME}/robots/tiago/state").json()["time"] < time.time() - 5:
            assert time.monotonic() < deadline, (tmp_path / "bridge.log").read_text()
            time.sleep(0.1)
        try:
            yield Link(server.url, world, rosmaster, sim, bridge, tmp_path)
        finally:
            stop(bridge)
            stop(sim)
    world.close()


def test_heat_cup_end_to_end(link: Link) -> None:
    r = httpx.post(f"{link.url}/tasks/execute", json={"action": "heat", "object": "cup"}, headers=AUTH, timeout=60)
    assert r.status_code == 202, r.text
    job = link.wait_job(r.json()["id"], lambda j: j["status"] != "running")
    assert job["status"] == "done", (job["reason"], (link.logs / "bridge.log").read_text()[-2000:])
    assert all(s["status"] == "done" for s in job["steps"])
    assert all(c["status"] == "done" for s in job["steps"] for c in s["commands"])
    cup, mw = link.world.get(HOME, "cup"), link.world.get(HOME, "microwave")
    assert cup.relations.inside == "microwave" and cup.state["temperature"] == "Hot"
    assert mw.state["isOpen"] is False and mw.state["isToggledOn"] is True
    report = httpx.get(f"{link.url}/tasks/jobs/{job['id']}/consistency", timeout=10).json()
    assert report["within_tolerance"], report["violations"]
    assert report["twin_vs_robot"]["samples"] > 100 and len(report["trajectories"]) == 5


def test_infeasible_task_is_refused(link: Link) -> None:
    r = httpx.post(f"{link.url}/tasks/execute", json={"action": "heat", "object": "pot", "appliance": "microwave"},
                   headers=AUTH, timeout=60)
    assert r.status_code == 409 and r.json()["error"] == "TaskRefused" and "pot" in r.json()["detail"]


@pytest.mark.parametrize("victim", ["bridge", "master"])
def test_killing_the_link_mid_job_fails_it_clearly(link: Link, victim: str) -> None:
    r = httpx.post(f"{link.url}/tasks/execute", json={"action": "heat", "object": "cup"}, headers=AUTH, timeout=60)
    jid = r.json()["id"]
    running = link.wait_job(jid, lambda j: sum(s["status"] == "done" for s in j["steps"]) >= 2)
    assert running["status"] == "running"
    if victim == "bridge":
        stop(link.bridge)  # type: ignore[arg-type]
    else:
        link.master.stop()
    job = link.wait_job(jid, lambda j: j["status"] != "running", timeout_s=30)
    assert job["status"] == "failed"
    expected = "no state from robot 'tiago'" if victim == "bridge" else "ROS master"
    assert expected in job["reason"], job["reason"]
    done = [s for s in job["steps"] if s["status"] == "done"]
    failed = [s for s in job["steps"] if s["status"] == "failed"]
    assert len(done) >= 2 and len(failed) == 1
    # the twin holds what the robot did: the steps done are committed, nothing after them
    assert link.world.get(HOME, "microwave").state["isOpen"] is True
    assert link.world.get(HOME, "microwave").state["isToggledOn"] is False
