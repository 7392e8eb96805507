"""The command endpoints over HTTP: the twin queues, the bridge claims and reports; bad input changes nothing."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
from api_fixtures import AUTH, TOKEN, UvicornThread

from api.app import create_app
from semantic_twin.world import World

BASE = "/homes/paper_lab/robots/tiago/commands"


@pytest.fixture(scope="module")
def url(ontology) -> Iterator[str]:  # type: ignore[no-untyped-def]
    world = World.open(None, ontology=ontology)
    world.load_bundled_scene("paper_lab")
    with UvicornThread(create_app(world, token=TOKEN)) as server:
        yield server.url
    world.close()


def test_queue_claim_report(url: str) -> None:
    goal = {"kind": "move_base", "goal": {"x": 3.3, "y": -2.4, "yaw": -1.57}}
    assert httpx.post(url + BASE, json=goal).status_code == 401
    r = httpx.post(url + BASE, json=goal, headers=AUTH)
    assert r.status_code == 201 and r.json()["status"] == "queued"
    cid = r.json()["id"]
    grip = httpx.post(url + BASE, json={"kind": "gripper", "close": True}, headers=AUTH).json()
    assert grip["targets"] == {"hand_thumb_joint": 2.37, "hand_index_joint": 2.37, "hand_mrl_joint": 3.5}
    claimed = httpx.post(url + BASE + "/claim", headers=AUTH).json()
    assert [c["id"] for c in claimed["commands"]] == [cid, grip["id"]] and set(claimed["active"]) == {cid, grip["id"]}
    assert httpx.get(f"{url}{BASE}/{cid}").json()["status"] == "sent"
    assert httpx.post(url + BASE + "/claim?wait_s=0.2", headers=AUTH).json()["commands"] == []
    r = httpx.post(f"{url}{BASE}/{cid}/report", json={"status": "failed", "reason": "no map"}, headers=AUTH)
    assert r.json()["status"] == "failed" and r.json()["reason"] == "robot side: no map"
    listed = httpx.get(url + BASE, params={"status": "failed"}).json()["commands"]
    assert [c["id"] for c in listed] == [cid]


@pytest.mark.parametrize("path, body, status, error", [
    (BASE, {"kind": "fly"}, 422, "InvalidCommandError"),
    (BASE, {"kind": "gripper"}, 422, "InvalidCommandError"),
    ("/homes/paper_lab/robots/cup/commands", {"kind": "gripper", "close": True}, 422, "InvalidCommandError"),
    ("/homes/paper_lab/robots/nobody/commands", {"kind": "gripper", "close": True}, 404, "UnknownObjectError"),
    ("/homes/nohome/robots/tiago/commands", {"kind": "gripper", "close": True}, 404, "UnknownHomeError"),
    (BASE + "/c999999/report", {"status": "failed", "reason": "x"}, 404, "UnknownCommandError"),
])
def test_bad_commands_answer_4xx_and_queue_nothing(url: str, path: str, body: dict, status: int, error: str) -> None:
    before = httpx.get(url + BASE).json()["commands"]
    r = httpx.post(url + path, json=body, headers=AUTH)
    assert r.status_code == status and r.json()["error"] == error, r.text
    assert httpx.get(url + BASE).json()["commands"] == before


def test_unknown_job_and_command(url: str) -> None:
    assert httpx.get(url + "/tasks/jobs/j999").status_code == 404
    assert httpx.get(url + BASE + "/c424242").status_code == 404
    assert httpx.get(url + BASE + "/nonsense").status_code == 422
