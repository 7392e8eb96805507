"""Bags written by rosbags in all three formats replay into a running twin: its robot history carries the
bag's timestamps and states."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from api_fixtures import TOKEN, UvicornThread

from api.app import create_app
from robot_link.bag import replay
from robot_link.record import record
from robot_link.sim import Pose2D, SimTiago
from robot_link.tiago import ARM_JOINTS, tiago_urdf, urdf_limits
from robot_link.twin import TwinLink
from semantic_twin.world import World

# Transitional: these run against the live-twin state API (issue 11) once it is merged.
pytestmark = pytest.mark.skipif(not hasattr(World, "set_robot_state"), reason="needs the live-twin state API (issue 11)")

STATE = "/homes/paper_lab/robots/tiago/state"


@pytest.fixture
def twin(ontology) -> Iterator[str]:  # type: ignore[no-untyped-def]
    world = World.open(None, ontology=ontology)
    world.load_bundled_scene("paper_lab")
    with UvicornThread(create_app(world, token=TOKEN)) as server:
        yield server.url
    world.close()


def swing(sim: SimTiago, t: float) -> None:
    if t == 0.0:
        sim.follow(ARM_JOINTS[:1], [{"positions": [1.2], "time_from_start": 1.0}])


@pytest.mark.parametrize("name", ["run.bag", "run.mcap", "run.db3"])
def test_bag_replays_into_the_twin_with_its_history(twin: str, tmp_path: Path, name: str) -> None:
    # the twin's history starts when its home was created: a recording of the robot from after that
    start = time.time()
    robot = SimTiago.at(urdf_limits(tiago_urdf()), Pose2D(3.3, -2.4, 0.0))
    record(tmp_path / name, robot, 2.0, start_s=start, script=swing)
    path = tmp_path / name if name.endswith(".bag") else next((tmp_path / "run").glob(f"*{Path(name).suffix}"))
    sent: list[dict] = []
    link = TwinLink(twin, TOKEN, "paper_lab", "tiago")

    def send(state: dict) -> None:
        link.put_state(state)
        sent.append(state)
    replay(path, send, rate=None)
    now = httpx.get(twin + STATE).json()
    assert now["time"] == pytest.approx(sent[-1]["time"]) and now["time"] == pytest.approx(start + 2.0)
    assert now["joints"]["arm_1_joint"] == pytest.approx(1.2)
    assert now["base"] == pytest.approx({"x": 3.3, "y": -2.4, "yaw": 0.0})
    mid = next(s for s in sent if s["time"] >= start + 0.5)  # mid-swing, in bag time
    then = httpx.get(twin + STATE, params={"at": repr(mid["time"])}).json()
    assert then["time"] <= mid["time"] and then["time"] >= start
    assert 0.2 < then["joints"]["arm_1_joint"] < 1.2  # the history holds the swing, at bag times
