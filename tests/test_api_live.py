"""The live twin over HTTP: state by PUT and WebSocket, the SSE change stream, `at=` reads, replay to Rerun."""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from api_fixtures import AUTH, TOKEN, UvicornThread

from api.app import create_app
from semantic_twin.client import TwinClient
from semantic_twin.events import Event
from semantic_twin.grasp_drive import grasp_messages, standing_pose
from semantic_twin.ontology import Ontology
from semantic_twin.viz.replay import replay
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World

H = "paper_lab"


@pytest.fixture
def served(ontology: Ontology) -> Iterator[tuple[str, World]]:
    world = World(EmbeddedStore(None), ontology)
    world.load_bundled_scene(H)
    with UvicornThread(create_app(world, token=TOKEN)) as server:
        yield server.url, world
    world.close()


def follow(client: TwinClient, after: int, into: list[Event], stop: threading.Event) -> threading.Thread:
    def run() -> None:
        for e in client.events(H, after=after, follow=True):
            into.append(e)
            if stop.is_set():
                return
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def wait_for(predicate, timeout: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.01)


def test_a_grasp_driven_over_the_websocket_streams_every_step_and_replays(served: tuple[str, World],
                                                                          tmp_path: Path) -> None:
    url, world = served
    client = TwinClient(url, token=TOKEN)
    start = client.events(H, after=0, limit=10_000)[-1].seq
    streamed: list[Event] = []
    stop = threading.Event()
    follower = follow(TwinClient(url), start, streamed, stop)
    msgs = grasp_messages(world, H, "cup", standing_pose(world, H, "cup", "tiago"), support="table2",
                          t0=time.time() + 1000.0)
    with client.state_stream(H, "tiago") as ws:
        for m in msgs[:-1]:
            ws.send(m)
        assert ws.refusals(timeout=0.2) == []
    client.set_robot_state(H, "tiago", msgs[-1])  # the last step by PUT: both transports, one stream
    wait_for(lambda: len(streamed) >= len(msgs))
    # Every step, in order, each carrying the state it set.
    assert [e.robots["tiago"].time for e in streamed[:len(msgs)]] == [m["time"] for m in msgs]
    assert [e.seq for e in streamed] == sorted({e.seq for e in streamed})
    state = client.robot_state(H, "tiago")
    cup = client.get(H, "cup")
    assert state.held == "cup" and cup.state["isPickedUp"] is True and "tiago" in cup.relations.near
    assert cup.pose.z == pytest.approx(0.95, abs=1e-6)
    # `at=` each step's time answers with that step's world.
    for m, e in zip(msgs, streamed):
        then = client.at(H, m["time"])
        expected = e.objects.get("cup") or world.at(H, m["time"]).get(H, "cup")
        assert then.get(H, "cup") == expected
        assert then.robot_state(H, "tiago") == e.robots["tiago"]
        assert [o.id for o in then.objects(H, near="tiago")] == [o.id for o in world.at(H, m["time"]).objects(H, near="tiago")]
    first = client.at(H, msgs[0]["time"]).get(H, "cup")
    assert first.pose.z == pytest.approx(0.75) and first.relations.on_top_of == "table2"
    versions = client.history(H, "cup", msgs[0]["time"], msgs[-1]["time"])
    assert [v[2].pose.z for v in versions][-1] == pytest.approx(0.95) and all(v[2] is not None for v in versions)
    # The recorded history replays to a Rerun recording that verifies.
    out = tmp_path / "grasp.rrd"
    summary = replay(world, H, out)
    assert summary.events == len(world.events(H)) - 1 and summary.robot_samples >= len(msgs)
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(out)],
                            capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    from rerun.chunk import RrdReader
    entities = RrdReader(str(out)).store().schema().entity_paths()
    assert "/semantic/events" in entities and "/physical/joints/arm_1_joint" in entities
    assert "/geometric/objects/cup" in entities
    # The follower leaves on its next event: its open stream would otherwise hold the server's shutdown.
    stop.set()
    client.set_robot_state(H, "tiago", {"time": msgs[-1]["time"] + 1.0})
    follower.join(timeout=10)
    assert not follower.is_alive()


def test_bad_state_is_refused_with_the_joint_and_its_limit(served: tuple[str, World]) -> None:
    url, world = served
    seq = world.events(H)[-1].seq
    with httpx.Client(base_url=url, headers=AUTH) as http:
        r = http.put(f"/homes/{H}/robots/tiago/state", json={"joints": {"arm_4_joint": 3.0}})
        assert r.status_code == 422
        assert r.json()["error"] == "InvalidRobotStateError"
        assert "arm_4_joint" in r.json()["detail"] and "2.35619449019" in r.json()["detail"]
        r = http.put(f"/homes/{H}/robots/tiago/state", content=b'{"joints": {"arm_1_joint": NaN}}',
                     headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and "arm_1_joint" in r.json()["detail"]
        r = http.put(f"/homes/{H}/robots/tiago/state", json={"joints": {"elbow": 0.1}})
        assert r.status_code == 422 and "unknown joint 'elbow'" in r.json()["detail"]
        assert http.put(f"/homes/{H}/robots/cup/state", json={}).status_code == 404
        assert http.get(f"/homes/{H}/robots/tiago/state", params={"at": "noon"}).status_code == 422
        assert http.get(f"/homes/{H}/objects/cup", params={"at": 5.0}).status_code == 422  # before the history
    assert httpx.put(f"{url}/homes/{H}/robots/tiago/state", json={}).status_code == 401
    with TwinClient(url) as anonymous, anonymous.state_stream(H, "tiago") as ws:
        refused = ws.refusals(timeout=5.0)
        assert refused and refused[0]["error"] == "Unauthorized"
    with TwinClient(url, token=TOKEN).state_stream(H, "tiago") as ws:
        ws.send({"joints": {"torso_lift_joint": 0.9}})
        ws.send({"base": {"x": math.nan}})
        refused = ws.refusals(timeout=5.0)
        wait_for(lambda: len(refused) >= 2 or bool(refused.extend(ws.refusals(timeout=0.5))))
        assert [r["error"] for r in refused] == ["InvalidRobotStateError"] * 2
        assert "torso_lift_joint" in refused[0]["detail"] and "0.35" in refused[0]["detail"]
    assert world.events(H)[-1].seq == seq


def test_the_event_page_and_sse_resume(served: tuple[str, World]) -> None:
    url, world = served
    for x in (3.0, 3.1, 3.2):
        world.move(H, "apple", {"x": x, "y": -3.3, "z": 0.75})
    with httpx.Client(base_url=url) as http:
        page = http.get(f"/homes/{H}/events", params={"after": 1, "limit": 2}).json()
        assert [e["seq"] for e in page["events"]] == [2, 3] and page["last_seq"] == 3
        assert page["events"][0]["objects"]["apple"]["pose"]["x"] == 3.0
        assert set(page["events"][0]) == {"seq", "time", "source", "objects", "robots"}
        assert http.get(f"/homes/{H}/events", params={"limit": 0}).status_code == 422
        assert http.get("/homes/nowhere/events").status_code == 404
        with http.stream("GET", f"/homes/{H}/events", headers={"Accept": "text/event-stream",
                                                               "Last-Event-ID": "2"}) as r:
            assert r.headers["content-type"].startswith("text/event-stream")
            ids = []
            for line in r.iter_lines():
                if line.startswith("id:"):
                    ids.append(int(line[3:]))
                if len(ids) == 2:
                    break
        assert ids == [3, 4]
        versions = http.get(f"/homes/{H}/objects/apple/history", params={"from": world.events(H)[2].time}).json()
        assert [v["object"]["pose"]["x"] for v in versions["versions"]] == [3.1, 3.2]
        assert http.get(f"/homes/{H}/objects/apple/history", params={"from": 10, "to": 5}).status_code == 422


class CuttableProxy:
    """A TCP relay on 127.0.0.1 whose open connections can be cut (a dropped network path)."""

    def __init__(self, target_port: int) -> None:
        import socket

        self.target_port = target_port
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen()
        self.port = self.listener.getsockname()[1]
        self.open: list = []
        self.accepted = 0
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        import socket

        while True:
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            try:
                upstream = socket.create_connection(("127.0.0.1", self.target_port))
            except OSError:  # the server is gone (the test is over)
                client.close()
                continue
            self.open += [client, upstream]
            self.accepted += 1
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    @staticmethod
    def _pipe(a, b) -> None:  # type: ignore[no-untyped-def]
        try:
            while data := a.recv(65536):
                b.sendall(data)
        except OSError:
            pass
        finally:
            for s in (a, b):
                with contextlib.suppress(OSError):
                    s.close()

    def cut(self) -> None:
        import socket

        for s in self.open:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
                s.close()
        self.open = []

    def close(self) -> None:
        self.cut()
        self.listener.close()


def test_the_client_follows_the_stream_across_a_dropped_connection(served: tuple[str, World]) -> None:
    url, world = served
    proxy = CuttableProxy(int(url.rsplit(":", 1)[1]))
    try:
        got: list[Event] = []
        stop = threading.Event()
        start = world.events(H)[-1].seq
        follow(TwinClient(f"http://127.0.0.1:{proxy.port}"), start, got, stop)
        wait_for(lambda: proxy.accepted == 1)
        for x in (3.0, 3.1):
            world.move(H, "apple", {"x": x, "y": -3.3, "z": 0.75})
        wait_for(lambda: len(got) == 2)
        proxy.cut()  # the path drops; meanwhile the twin moves on
        for x in (3.2, 3.3):
            world.move(H, "apple", {"x": x, "y": -3.3, "z": 0.75})
        wait_for(lambda: len(got) == 4)
        stop.set()
        assert proxy.accepted >= 2  # it reconnected
        assert [e.seq for e in got] == list(range(start + 1, start + 5))  # resumed after the last one: no gap, no repeat
        assert [e.objects["apple"].pose.x for e in got] == [3.0, 3.1, 3.2, 3.3]
    finally:
        proxy.close()


def test_a_batch_over_the_websocket_is_applied_in_order_with_its_samples_or_refused_whole(
        served: tuple[str, World]) -> None:
    url, world = served
    before = world.events(H)[-1].seq
    sub = world.subscribe(H)
    t0 = time.time() + 1000.0
    batch = [{"time": t0 + 0.01 * i, "joints": {"head_1_joint": 0.01 * i}} for i in range(30)]
    with TwinClient(url, token=TOKEN).state_stream(H, "tiago") as ws:
        ws.send(batch)
        ws.send([{"time": t0 + 1.0, "joints": {"head_1_joint": 0.1}}, {"joints": {"head_1_joint": 9.0}}])
        refused = ws.refusals(timeout=10.0)
    assert len(refused) == 1 and "head_1_joint" in refused[0]["detail"]  # the second batch: refused whole
    events = sub.drain()  # each frame is answered after its events are published
    sub.close()
    assert [e.robots["tiago"].time for e in events] == [m["time"] for m in batch]
    assert [e.seq for e in events] == sorted({e.seq for e in events}) and events[0].seq > before
    assert world.robot_state(H, "tiago").time == batch[-1]["time"]
    # 0.3 s of 100 Hz telemetry holds 10 Hz history samples, stored with the batch; the rest is live only.
    samples = [e for e in events if e.stored]
    assert len(samples) >= 3 and [e.seq for e in world.events(H, after=before)] == [e.seq for e in samples]
    between = samples[1].time + 0.005
    assert world.at(H, between).robot_state(H, "tiago") == samples[1].robots["tiago"]


def test_a_state_put_behind_a_busy_world_waits_off_the_event_loop(served: tuple[str, World]) -> None:
    """While a writer holds the world, a state PUT waits on the pool: the server answers other requests meanwhile,
    and the PUT lands once the writer is done."""
    url, world = served
    answers: list[httpx.Response] = []
    with world._lock:  # a long write in progress
        t = threading.Thread(target=lambda: answers.append(httpx.put(
            f"{url}/homes/{H}/robots/tiago/state", json={"joints": {"head_1_joint": 0.25}}, headers=AUTH, timeout=30)))
        t.start()
        time.sleep(0.3)
        assert httpx.get(f"{url}/health", timeout=5).status_code == 200  # the loop is not stuck behind the lock
        assert not answers
    t.join(30)
    assert answers and answers[0].status_code == 200, answers
    assert world.robot_state(H, "tiago").joints["head_1_joint"] == pytest.approx(0.25)


def test_the_first_state_message_loads_the_robot_model_off_the_event_loop(ontology: Ontology) -> None:
    """Loading the robot model (~1 s) on the first state message must not stall the server's other requests."""
    world = World(EmbeddedStore(None), ontology)
    world.load_bundled_scene(H)
    try:
        done, _ = world.try_now(world.robot_state, H, "tiago")
        assert not done  # the model is not loaded: a caller on an event loop is sent to a thread
        with UvicornThread(create_app(world, token=TOKEN)) as server:
            t = threading.Thread(target=lambda: httpx.put(f"{server.url}/homes/{H}/robots/tiago/state",
                                                          json={"joints": {}}, headers=AUTH, timeout=60))
            t.start()
            while t.is_alive():  # the server answers meanwhile
                assert httpx.get(f"{server.url}/health", timeout=30).status_code == 200
            t.join()
        assert world.try_now(world.robot_state, H, "tiago")[0]  # loaded now: answered right here
    finally:
        world.close()
