"""The served process: SIGTERM/SIGINT drain and close the world (exit 0, snapshots written); a SIGKILL mid-stream
loses no acknowledged write. `--soak` runs the kill loop for longer."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from api_fixtures import TOKEN, free_port, wait_http

ROOT = Path(__file__).resolve().parents[1]
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def serve(data: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {**os.environ, "SEMANTIC_TWIN_TOKEN": TOKEN}
    proc = subprocess.Popen([sys.executable, "-m", "semantic_twin.app.cli", "serve", "--data", str(data), "--port",
                             str(port), "--query-workers", "1"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_http(url + "/health", proc, timeout=300)
    except RuntimeError:
        proc.kill()
        raise RuntimeError(f"serve did not come up: {proc.communicate()[1].decode()[-3000:]}") from None
    return proc, url


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data directory served once (ontology classified, paper lab loaded) and stopped cleanly."""
    data = tmp_path_factory.mktemp("lifecycle-template") / "data"
    proc, _ = serve(data)
    proc.terminate()
    assert proc.wait(30) == 0
    return data


@pytest.fixture()
def data(template: Path, tmp_path: Path) -> Path:
    """A copy of the template: each test starts from a served-once directory, without the first start's cost."""
    shutil.copytree(template, tmp_path / "data")
    return tmp_path / "data"


def _cup(oid: str, x: float) -> dict:
    return {"id": oid, "class": "Cup", "pose": {"x": x, "y": -3.3, "z": 0.75}, "size": {"x": 0.05, "y": 0.05, "z": 0.1}}


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_drains_and_closes_the_world(data: Path, sig: signal.Signals) -> None:
    (data / "snapshots" / "paper_lab.pickle").unlink()
    proc, url = serve(data)
    assert httpx.post(url + "/objects", json=_cup("c1", 3.0), headers=AUTH).status_code == 201
    # an in-flight request when the signal arrives is answered, not cut off
    out: dict[str, int] = {}
    connected = threading.Event()

    def in_flight() -> None:
        with httpx.Client(timeout=30) as c:
            c.get(url + "/health")  # the keep-alive connection is accepted before the signal
            connected.set()
            out["code"] = c.get(url + "/sparql", params={
                "query": "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f }"}).status_code

    th = threading.Thread(target=in_flight)
    th.start()
    assert connected.wait(30)
    time.sleep(1.0)  # the query is read and running
    proc.send_signal(sig)
    code = proc.wait(timeout=10)  # the drain is bounded (api.server.DRAIN_S) and World.close() is quick
    th.join(10)
    assert code == 0, proc.stderr.read().decode()[-2000:] if proc.stderr else ""
    assert out.get("code") in (200, 503)
    assert (data / "snapshots" / "paper_lab.pickle").is_file()  # World.close() ran


def _present(url: str) -> set[str]:
    rows = httpx.get(url + "/objects", params={"class": "Cup", "limit": 100000}).json()["objects"]
    return {o["id"] for o in rows}


def _writes_until_killed(proc: subprocess.Popen, url: str, round_no: int, writers: int, per_writer: int) -> set[str]:
    """Writers add objects until the server is SIGKILLed mid-stream; return the acknowledged ids."""
    acked: set[str] = set()
    lock = threading.Lock()
    started = threading.Barrier(writers + 1)

    def writer(w: int) -> None:
        started.wait()
        with httpx.Client(base_url=url, timeout=10) as c:
            for i in range(per_writer):
                oid = f"r{round_no}_w{w}_{i}"
                try:
                    r = c.post("/objects", json=_cup(oid, -4.0 + 0.06 * w + 0.002 * i), headers=AUTH)
                except httpx.HTTPError:
                    return  # the server is gone
                if r.status_code == 201:
                    with lock:
                        acked.add(oid)

    threads = [threading.Thread(target=writer, args=(w,)) for w in range(writers)]
    for t in threads:
        t.start()
    started.wait()
    # Mid-stream: kill once some writes are in. On a loaded machine the first acknowledgement can take
    # long, so the wait is for an outcome (at least one write acknowledged), bounded only as a backstop.
    soft, hard = time.monotonic() + 30, time.monotonic() + 300
    while len(acked) < 2 * writers and (time.monotonic() < soft or not acked) and time.monotonic() < hard:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    for t in threads:
        t.join(30)
    return acked


def test_sigkill_mid_stream_loses_no_acknowledged_write(data: Path, request: pytest.FixtureRequest) -> None:
    rounds = 30 if request.config.getoption("--soak") else 3
    acked: set[str] = set()
    proc, url = serve(data)
    for n in range(rounds):
        got = _writes_until_killed(proc, url, n, writers=8, per_writer=200)
        assert got, "no write was acknowledged before the kill"
        acked |= got
        proc, url = serve(data)  # the restart after the kill
        present = _present(url)
        assert acked <= present, sorted(acked - present)[:10]
    proc.terminate()
    proc.wait(10)
