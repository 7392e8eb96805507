"""Scale-out: two `semantic-twin serve` processes on one `oxigraph serve` store see each other's writes."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from api_fixtures import TOKEN, free_port, start_oxigraph, stop, wait_http
from semantic_twin import errors as E
from semantic_twin.client import TwinClient

ROOT = Path(__file__).resolve().parents[1]
HOME = "https://w3id.org/semantic-twin/home/paper_lab"


def serve(store_url: str, cache: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {**os.environ, "SEMANTIC_TWIN_TOKEN": TOKEN}
    proc = subprocess.Popen([sys.executable, "-m", "semantic_twin.app.cli", "serve", "--store", store_url,
                             "--data", str(cache), "--port", str(port)],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_http(url + "/health", proc, timeout=120)
    except RuntimeError:
        proc.kill()
        raise RuntimeError(proc.stderr.read().decode() if proc.stderr else "serve failed") from None
    return proc, url


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, str, str]]:
    ox_proc, store = start_oxigraph(tmp_path_factory.mktemp("shared-store"))
    cache = tmp_path_factory.mktemp("serve-cache")
    procs = []
    try:
        a, url_a = serve(store, cache)  # loads the paper lab into the empty store
        procs.append(a)
        b, url_b = serve(store, cache)  # finds it there
        procs.append(b)
        yield url_a, url_b, store
    finally:
        for p in procs:
            stop(p)
        stop(ox_proc)


def test_both_serve_the_same_store(pair: tuple[str, str, str]) -> None:
    url_a, url_b, store = pair
    for url in (url_a, url_b):
        assert httpx.get(url + "/homes").json()["homes"] == ["paper_lab"]
        assert httpx.get(url + "/health").json()["store"] == "RemoteStore"
    # and the data really is in oxigraph
    r = httpx.get(store + "/query", params={"query": f"ASK {{ GRAPH <{HOME}> {{ <{HOME}/cup> ?p ?o }} }}"},
                  headers={"Accept": "application/sparql-results+json"})
    assert r.json()["boolean"] is True


def test_writes_are_seen_by_the_other_process(pair: tuple[str, str, str]) -> None:
    url_a, url_b, _ = pair
    with TwinClient(url_a, token=TOKEN) as a, TwinClient(url_b, token=TOKEN) as b:
        a.add(None, id="shared_cup", cls="Cup", pose={"x": 3.0, "y": -3.3, "z": 0.75},
              size={"x": 0.08, "y": 0.08, "z": 0.1})
        seen = b.get(None, "shared_cup")
        assert seen.relations.on_top_of == "table2"
        assert "shared_cup" in [o.id for o in b.objects(None, on_top_of="table2")]
        b.move(None, "shared_cup", {"x": 3.9, "y": -1.3, "z": 0.75})
        assert a.get(None, "shared_cup").relations.on_top_of == "table1"
        # derived relations of the neighbours moved with it, in both views
        assert "shared_cup" in a.get(None, "mug").relations.near
        a.sparql_update(f"PREFIX : <https://w3id.org/semantic-twin/household#> "
                        f"INSERT DATA {{ <{HOME}/shared_cup> :isDirty true }}")
        assert b.get(None, "shared_cup").state["isDirty"] is True
        b.remove(None, "shared_cup")
        with pytest.raises(E.UnknownObjectError):
            a.get(None, "shared_cup")


def test_interleaved_writers_lose_nothing(pair: tuple[str, str, str]) -> None:
    """Writers on both processes; a conflicting write is refused whole (503, retry), never half-applied."""
    url_a, url_b, _ = pair
    with TwinClient(url_a, token=TOKEN) as a, TwinClient(url_b, token=TOKEN) as b:
        ids = []
        for i in range(10):
            client = a if i % 2 else b
            oid = f"w{i}"
            for _ in range(5):
                try:
                    client.add(None, id=oid, cls="Apple", pose={"x": 2.6 + 0.1 * i, "y": -3.7, "z": 0.75},
                               size={"x": 0.05, "y": 0.05, "z": 0.05})
                    break
                except E.StoreError:
                    continue
            ids.append(oid)
        assert [o.id for o in a.objects(None, cls="Apple") if o.id.startswith("w")] == sorted(ids)
        assert [o.id for o in b.objects(None, cls="Apple") if o.id.startswith("w")] == sorted(ids)
        for oid in ids:
            (a if oid < "w5" else b).remove(None, oid)
        assert not [o for o in a.objects(None, cls="Apple") if o.id.startswith("w")]


def test_concurrent_writers_on_both_processes(pair: tuple[str, str, str]) -> None:
    """Two threads write through different processes at once; every write lands (after retries) in both views."""
    import threading

    url_a, url_b, _ = pair
    conflicts = [0, 0]

    errors: list[BaseException] = []

    def writer(k: int, url: str) -> None:
        try:
            write(k, url)
        except BaseException as exc:  # surfaced by the assertion below, not lost in the thread
            errors.append(exc)

    def write(k: int, url: str) -> None:
        with TwinClient(url, token=TOKEN) as c:
            for i in range(8):
                for _ in range(20):
                    try:
                        c.add(None, id=f"c{k}_{i}", cls="Tomato", pose={"x": 0.5 + 0.1 * i, "y": -0.5 - k, "z": 0.0},
                              size={"x": 0.05, "y": 0.05, "z": 0.05})
                        break
                    except E.StoreError:  # the other process wrote meanwhile: nothing was written, retry
                        conflicts[k] += 1
                    except E.DuplicateObjectError:  # an earlier try did land after all
                        break

    threads = [threading.Thread(target=writer, args=(k, u)) for k, u in enumerate((url_a, url_b))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert not errors, errors
    want = sorted(f"c{k}_{i}" for k in range(2) for i in range(8))
    with TwinClient(url_a, token=TOKEN) as a, TwinClient(url_b, token=TOKEN) as b:
        for c in (a, b):
            assert [o.id for o in c.objects(None, cls="Tomato") if o.id.startswith("c")] == want
        for oid in want:
            a.remove(None, oid)
