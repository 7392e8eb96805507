"""Attacks from 127.0.0.1 without a token: none crashes, hijacks or stalls the service, and none changes the store."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import uvicorn

from api.app import create_app
from api.auth import Principal, load_tokens, loopback_hosts
from api.limits import Limits, guarded_h11
from api.query_runner import ProcessRunner, QueryJob
from api_fixtures import TOKEN, AUTH, api_ontology, free_port, snapshot  # noqa: F401
from semantic_twin import codec
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World

N = 10_000
NESTED = {
    "filter": "SELECT * WHERE { ?s ?p ?o FILTER(" + "(" * N + "true" + ")" * N + ") }",
    "groups": "SELECT * WHERE " + "{" * N + " ?s ?p ?o " + "}" * N,
    "subselect": "SELECT * WHERE { " + "{ SELECT * WHERE " * N + "{ ?s ?p ?o }" + " }" * N + " }",
    "union": "SELECT * WHERE { " + " UNION ".join(["{?s ?p ?o}"] * 3000) + " }",
    "optional": "SELECT * WHERE { ?s ?p ?o " + " ".join(["OPTIONAL {?s ?p ?o}"] * 3000) + " }",
    "or": "SELECT * WHERE { ?s ?p ?o FILTER(" + " || ".join(["true"] * N) + ") }",
    "path": "SELECT * WHERE { ?s " + "/".join(["<http://a>"] * 3000) + " ?o }",
}
HOME2 = "flat_2"


class Server:
    """uvicorn in a thread with the server's own h11 protocol (header timeout, connection cap)."""

    def __init__(self, app, limits: Limits = Limits()) -> None:  # type: ignore[no-untyped-def]
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=self.port, log_level="warning",
                                                    access_log=False, lifespan="off", http=guarded_h11(limits)))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> "Server":
        self.thread.start()
        while not self.server.started:
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)


@pytest.fixture(scope="module")
def world(api_ontology: Ontology, tmp_path_factory: pytest.TempPathFactory) -> Iterator[World]:  # noqa: F811
    # On disk, as `serve` runs it: queries are evaluated in worker processes.
    w = World(EmbeddedStore(tmp_path_factory.mktemp("hardening") / "store"), api_ontology)
    w.load_bundled_scene("paper_lab")
    w.create_home(HOME2)
    yield w
    w.close()


SCOPED = "scoped-token-0123456789"


@pytest.fixture(scope="module")
def server(world: World) -> Iterator[Server]:
    scoped = [(SCOPED, Principal("kitchen", frozenset({HOME2}), frozenset({"read", "write"})))]
    app = create_app(world, token=TOKEN, scoped_tokens=scoped, allowed_hosts=loopback_hosts(), query_timeout_s=2.0,
                     limits=Limits(header_timeout_s=0.5, body_timeout_s=0.5, max_anonymous_queries=2))
    with Server(app, Limits(header_timeout_s=0.5, max_connections=64)) as s:
        yield s
    app.state.query_runner.close()


@pytest.fixture()
def client(server: Server) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=30) as c:
        yield c


def _alive(c: httpx.Client) -> None:
    assert c.get("/sparql", params={"query": "ASK { ?s ?p ?o }"}).json()["boolean"] is True


@pytest.mark.parametrize("form", sorted(NESTED))
def test_deep_queries_are_refused_before_the_engine(client: httpx.Client, world: World, form: str) -> None:
    before = snapshot(world)
    r = client.post("/sparql", content=NESTED[form], headers={"Content-Type": "application/sparql-query"})
    assert r.status_code == 400, r.text[:300]
    assert r.json()["error"] == "RefusedQueryError" and "limit" in r.json()["detail"]
    u = client.post("/sparql/update", content="DELETE WHERE " + NESTED[form].split("WHERE ", 1)[1],
                    headers={"Content-Type": "application/sparql-update", **AUTH})
    assert u.status_code == 400, u.text[:300]
    _alive(client)
    assert snapshot(world) == before


@pytest.fixture()
def hanging_endpoint() -> Iterator[tuple[str, list[socket.socket]]]:
    """A TCP listener that accepts and never answers; the list collects the connections it got."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    srv.settimeout(0.2)
    got: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:
        while not stop.is_set():
            try:
                got.append(srv.accept()[0])
            except OSError:
                pass

    th = threading.Thread(target=accept, daemon=True)
    th.start()
    yield f"http://127.0.0.1:{srv.getsockname()[1]}/sparql", got
    stop.set()
    th.join(2)
    for s in got:
        s.close()
    srv.close()


def test_service_and_load_are_refused_and_fetch_nothing(client: httpx.Client, world: World,
                                                        hanging_endpoint: tuple[str, list[socket.socket]]) -> None:
    url, got = hanging_endpoint
    before = snapshot(world)
    for q in (f"SELECT * WHERE {{ SERVICE <{url}> {{ ?s ?p ?o }} }}",
              f"SELECT * WHERE {{ SERVICE SILENT <{url}> {{ ?s ?p ?o }} }}",
              "SELECT * WHERE { BIND(<%s> AS ?e) SERVICE ?e { ?s ?p ?o } }" % url):
        r = client.get("/sparql", params={"query": q})
        assert r.status_code == 400 and "SERVICE" in r.json()["detail"], r.text
    for u in (f"LOAD <{url}>", f"LOAD SILENT <{url}> INTO GRAPH <{codec.home_iri('paper_lab')}>",
              "LOAD <file:///etc/passwd>"):
        r = client.post("/sparql/update", data={"update": u}, headers=AUTH)
        assert r.status_code == 400 and "LOAD" in r.json()["detail"] and "root:" not in r.text, r.text
    time.sleep(0.3)
    assert got == []  # nothing connected to the endpoint
    _alive(client)
    assert snapshot(world) == before


@pytest.mark.parametrize("update", [
    "DROP GRAPH <http://example.org/missing>",
    "CLEAR GRAPH <http://example.org/missing>",
    "INSERT DATA { <https://w3id.org/semantic-twin/home/paper_lab/cup> rdfs:label \"x\" } ; "
    "DROP GRAPH <http://example.org/missing>",
])
def test_failing_updates_are_400_and_change_nothing(client: httpx.Client, world: World, update: str) -> None:
    before = snapshot(world)
    r = client.post("/sparql/update", data={"update": update}, headers=AUTH)
    assert r.status_code == 400 and set(r.json()) == {"error", "detail"}, r.text
    assert snapshot(world) == before


def test_framework_errors_have_the_error_body(client: httpx.Client) -> None:
    r = client.get("/no/such/endpoint")
    assert r.status_code == 404 and r.json()["error"] == "NotFound"
    r = client.put("/objects/cup", json={})
    assert r.status_code == 405 and r.headers["allow"] == "GET, PATCH, DELETE" and r.json()["error"]
    r = client.delete("/sparql")
    assert r.status_code == 405 and r.headers["allow"] == "GET, HEAD, POST"
    r = client.post("/objects", content='{"id": "x"}', headers={"Content-Type": "text/plain", **AUTH})
    assert r.status_code == 415 and r.json()["error"] == "UnsupportedMediaType"
    r = client.post("/sparql", content="ASK {}", headers={"Content-Type": "text/plain"})
    assert r.status_code == 415 and r.json()["error"] == "UnsupportedMediaType"
    r = client.get("/objects", params={"bogus": "1"})
    assert r.status_code == 422 and r.json()["error"]


def test_minor_inputs(client: httpx.Client, world: World) -> None:
    before = snapshot(world)
    tiny = {"id": "speck", "class": "Cup", "pose": {"x": 3.0, "y": -3.3, "z": 0.75},
            "size": {"x": 1e-320, "y": 0.08, "z": 0.1}}
    assert client.post("/objects", json=tiny, headers=AUTH).status_code == 422
    dup = '{"id": "a", "id": "b", "class": "Cup", "pose": {"x": 0, "y": 0}, "size": {"x": 1, "y": 1, "z": 1}}'
    r = client.post("/objects", content=dup, headers={"Content-Type": "application/json", **AUTH})
    assert r.status_code == 400 and r.json()["error"] == "DuplicateKey"
    cup = client.get("/objects/cup").json()
    assert client.patch("/objects/cup", json={}, headers=AUTH).status_code == 200
    assert client.patch("/objects/cup", json={"state": cup["state"], "pose": cup["pose"]},
                        headers=AUTH).status_code == 200
    assert snapshot(world) == before  # no new revision


def test_anonymous_queries_are_bounded_with_429(server: Server) -> None:
    slow = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"
    codes: list[int] = []

    def one() -> None:
        with httpx.Client(base_url=server.url, timeout=30) as c:
            codes.append(c.get("/sparql", params={"query": slow}).status_code)

    threads = [threading.Thread(target=one) for _ in range(2)]
    for t in threads:
        t.start()
    time.sleep(0.5)
    with httpx.Client(base_url=server.url, timeout=30) as c:
        r = c.get("/sparql", params={"query": "ASK {}"})
        assert r.status_code == 429 and r.headers["retry-after"] and r.json()["error"] == "TooManyRequests"
        assert c.get("/sparql", params={"query": "ASK {}"}, headers=AUTH).status_code in (200, 503)  # a token passes
    for t in threads:
        t.join(60)


def test_host_header_is_checked(client: httpx.Client) -> None:
    r = client.get("/objects/cup", headers={"Host": "evil.example:8000"})
    assert r.status_code == 421 and r.json()["error"] == "MisdirectedRequest"
    assert client.get("/objects/cup", headers={"Host": "localhost:8000"}).status_code == 200


def test_half_sent_requests_are_dropped(server: Server) -> None:
    socks = []
    for _ in range(20):
        s = socket.create_connection(("127.0.0.1", server.port))
        s.sendall(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # the head never ends
        socks.append(s)
    body = socket.create_connection(("127.0.0.1", server.port))
    body.sendall(b"POST /objects HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                 b"Content-Length: 100\r\n\r\n{")
    for s in socks:
        s.settimeout(5)
        assert s.recv(100) == b""  # closed by the server
        s.close()
    body.settimeout(5)
    assert b"408" in body.recv(1000).split(b"\r\n")[0]
    body.close()


def test_scoped_tokens(client: httpx.Client, world: World) -> None:
    scoped = {"Authorization": f"Bearer {SCOPED}"}
    assert client.get("/homes", headers=scoped).json()["homes"] == [HOME2]
    assert client.get(f"/homes/{HOME2}/objects", headers=scoped).status_code == 200
    assert client.get("/homes/paper_lab/objects/cup", headers=scoped).status_code == 403
    assert client.delete("/homes/paper_lab/objects/cup", headers=scoped).status_code == 403
    lab = codec.home_iri("paper_lab")
    for params in ({"query": f"SELECT * WHERE {{ GRAPH <{lab}> {{ ?s ?p ?o }} }}"},
                   {"query": f"SELECT * FROM <{lab}> WHERE {{ ?s ?p ?o }}"},
                   {"query": "ASK {}", "default-graph-uri": lab},
                   {"query": "ASK {}", "named-graph-uri": lab},
                   {"query": "ASK {}", "home": "paper_lab"}):
        r = client.get("/sparql", params=params, headers=scoped)
        assert r.status_code == 403, (params, r.text)
    # what the text check cannot see still finds nothing outside its homes
    r = client.get("/sparql", headers=scoped, params={
        "query": "PREFIX h: <https://w3id.org/semantic-twin/> SELECT ?g WHERE { GRAPH ?g { ?s ?p ?o } }"})
    graphs = {b["g"]["value"] for b in r.json()["results"]["bindings"]}
    assert r.status_code == 200 and lab not in graphs
    r = client.get("/sparql", headers=scoped, params={"query": "SELECT (COUNT(*) AS ?n) WHERE { ?s a :Cup }"})
    assert r.json()["results"]["bindings"][0]["n"]["value"] == "0"


def test_token_file(tmp_path: Path) -> None:
    f = tmp_path / "tokens.toml"
    f.write_text('[tokens.robot]\ntoken = "0123456789abcdef0"\nhomes = ["a", "b"]\nrights = ["read"]\n'
                 '[tokens.ops]\ntoken = "fedcba98765432100"\nhomes = ["*"]\nrights = ["read", "write"]\n')
    (robot_secret, robot), (_, ops) = load_tokens(f)
    assert robot_secret == "0123456789abcdef0" and robot.homes == {"a", "b"} and robot.rights == {"read"}
    assert ops.homes is None and ops.may("write", "anything")
    f.write_text('[tokens.bad]\ntoken = "short"\nhomes = ["a"]\n')
    with pytest.raises(ValueError, match="16 characters"):
        load_tokens(f)


def test_openapi_declares_the_real_codes(client: httpx.Client) -> None:
    spec = client.get("/openapi.json").json()
    get = spec["paths"]["/sparql"]["get"]["responses"]
    assert {"200", "400", "403", "406", "429", "503"} <= set(get)
    assert "application/sparql-results+json" in get["200"]["content"] and "text/turtle" in get["200"]["content"]
    post = spec["paths"]["/objects"]["post"]["responses"]
    assert {"201", "401", "409", "415", "422"} <= set(post)
    assert "application/sparql-update" in spec["paths"]["/sparql/update"]["post"]["requestBody"]["content"]


def test_runaway_queries_do_not_hold_the_endpoint(server: Server, world: World) -> None:
    """Four runaway aggregates against two worker processes: each gets 503 at its deadline, its worker is
    replaced, and the next query is answered (no 'still finishing' 503 after the runaways)."""
    runner = server.server.config.app.state.query_runner
    killed = runner.killed
    slow = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"
    codes: list[int] = []

    def one() -> None:
        with httpx.Client(base_url=server.url, timeout=60) as c:
            codes.append(c.get("/sparql", params={"query": slow}, headers=AUTH).status_code)

    threads = [threading.Thread(target=one) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert codes == [503] * 4
    assert runner.killed >= killed + 2
    with httpx.Client(base_url=server.url, timeout=60) as c:
        r = c.get("/sparql", params={"query": "SELECT (COUNT(*) AS ?n) WHERE { ?s a :Cup }", "home": "paper_lab"})
        assert r.status_code == 200, r.text
        assert c.get("/objects/cup").status_code == 200


def test_a_worker_that_dies_mid_query_answers_503_and_is_replaced(server: Server) -> None:
    """A worker killed while it evaluates (the OOM killer, a crash): that query gets 503 saying so at once,
    not at its deadline, and the next query is answered by the replacement."""
    runner = server.server.config.app.state.query_runner
    small = {"query": "SELECT (COUNT(*) AS ?n) WHERE { ?s a :Cup }", "home": "paper_lab"}
    deadline = time.monotonic() + 30
    while len(runner.worker_pids) < runner.workers and time.monotonic() < deadline:
        time.sleep(0.05)  # replacements of an earlier test's workers may still be starting
    warm = [threading.Thread(target=lambda: httpx.get(f"{server.url}/sparql", params=small, timeout=60))
            for _ in range(runner.workers)]
    for w in warm:  # every worker has started and answered once, so the slow query is taken at once
        w.start()
    for w in warm:
        w.join(60)
    before = set(runner.worker_pids)
    assert len(before) == runner.workers
    slow = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"
    answers: list[httpx.Response] = []
    t = threading.Thread(target=lambda: answers.append(
        httpx.get(f"{server.url}/sparql", params={"query": slow}, headers=AUTH, timeout=60)))
    t0 = time.monotonic()
    t.start()
    time.sleep(0.5)  # it is being evaluated by one of the workers now
    for pid in before:  # both, so whichever holds it dies; the idle one is replaced as well
        os.kill(pid, signal.SIGKILL)
    t.join(60)
    assert answers and answers[0].status_code == 503, answers
    assert "died" in answers[0].json()["detail"] and time.monotonic() - t0 < runner.timeout_s
    with httpx.Client(base_url=server.url, timeout=60) as c:
        r = c.get("/sparql", params=small)
        for _ in range(50):  # the idle worker's death is noticed by the query that draws it, which gets 503 too
            if r.status_code == 200:
                break
            r = c.get("/sparql", params=small)
        assert r.status_code == 200, r.text  # both first workers are dead: a replacement answered
    assert set(runner.worker_pids) - before


def test_a_worker_past_its_memory_limit_is_replaced_after_answering(world: World) -> None:
    runner = ProcessRunner(world, Path(world.store.path), workers=1, max_worker_rss=1 << 20)  # 1 MiB: every worker
    try:
        pids = []
        for _ in range(3):
            answer = asyncio.run(runner.run(QueryJob("ASK { ?s ?p ?o }", None, None, None)))
            assert answer.body and answer.source == "store"  # the query that crossed the limit is answered
            deadline = time.monotonic() + 30
            while (not runner.worker_pids or runner.worker_pids[0] in pids) and time.monotonic() < deadline:
                time.sleep(0.02)
            pids += runner.worker_pids
        assert len(set(pids)) == 3 and runner.killed == 0  # replaced each time, none counted as killed
    finally:
        runner.close()


def test_a_worker_started_by_a_large_server_is_not_taken_for_a_large_worker(world: World) -> None:
    """A worker measures its own memory, not its parent's: Linux keeps a process's peak RSS across execve,
    so a worker judged by getrusage's peak was replaced after every query whenever the server was large."""
    ballast = bytearray(600 << 20)  # the server (this process) over the 512 MiB limit, every page touched
    ballast[::4096] = b"\x01" * len(range(0, len(ballast), 4096))
    runner = ProcessRunner(world, Path(world.store.path), workers=1)
    try:
        pids = set()
        for _ in range(3):
            asyncio.run(runner.run(QueryJob("ASK { ?s ?p ?o }", None, None, None)))
            pids |= set(runner.worker_pids)
        assert len(pids) == 1  # the same worker answered all three
    finally:
        runner.close()
        del ballast


@pytest.mark.parametrize("isolation", ["process", "thread"])
def test_an_allowed_service_that_hangs_ends_at_its_read_timeout(
        world: World, hanging_endpoint: tuple[str, list[socket.socket]], isolation: str) -> None:
    """--sparql-service-allow: the endpoint is reached through the relay, its silence ends at the read timeout
    (503 naming it, long before the 30 s query deadline: no worker is killed), and the next query is answered.
    A LOAD from it ends the same way and changes nothing."""
    from semantic_twin.sparql_guard import QueryLimits

    url, got = hanging_endpoint
    app = create_app(world, token=TOKEN, query_timeout_s=30.0, query_workers=1, isolation=isolation,
                     query_limits=QueryLimits(service_allow=(url,), service_connect_timeout_s=0.5,
                                              service_read_timeout_s=0.5))
    runner = app.state.query_runner
    before = snapshot(world)
    try:
        with Server(app) as s, httpx.Client(base_url=s.url, timeout=60) as c:
            assert c.get("/sparql", params={"query": "ASK {}"}).status_code == 200  # the worker is up
            killed = getattr(runner, "killed", 0)
            r = c.get("/sparql", params={"query": f"SELECT * WHERE {{ SERVICE <{url}> {{ ?s ?p ?o }} }}"})
            assert r.status_code == 503 and "read timeout" in r.json()["detail"], r.text
            assert "time limit" not in r.json()["detail"] and getattr(runner, "killed", 0) == killed
            assert got  # it did connect: the endpoint is allowed
            r = c.get("/sparql", params={"query": f"SELECT * WHERE {{ SERVICE <{url}x> {{ ?s ?p ?o }} }}"})
            assert r.status_code == 400  # not the allowed URL
            r = c.post("/sparql/update", data={"update": f"LOAD <{url}> INTO GRAPH <{codec.home_iri('paper_lab')}>"},
                       headers=AUTH)
            assert r.status_code == 503 and "read timeout" in r.json()["detail"], r.text
            assert snapshot(world) == before
            r = c.get("/sparql", params={"query": "ASK { ?s ?p ?o }"})
            assert r.status_code == 200 and r.json()["boolean"] is True
    finally:
        runner.close()
        app.state.service_relay.close()


@pytest.fixture()
def secret_document() -> Iterator[tuple[str, list[str]]]:
    """An HTTP server on 127.0.0.1 answering every GET with a broken Turtle document holding a secret line."""
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    hits: list[str] = []

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - the http.server hook
            hits.append(self.path)
            body = b"root:x:0:0:SECRET-LINE\n<broken turtle"
            self.send_response(200)
            self.send_header("content-type", "text/turtle")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}/doc.ttl", hits
    srv.shutdown()
    srv.server_close()
    th.join(5)


def test_an_allowed_load_of_a_broken_document_is_refused_without_quoting_it(
        world: World, secret_document: tuple[str, list[str]]) -> None:
    """The fetched content never comes back in the error, the document is fetched once, and nothing changes."""
    from semantic_twin.sparql_guard import QueryLimits

    url, hits = secret_document
    app = create_app(world, token=TOKEN, isolation="thread", query_limits=QueryLimits(service_allow=(url,)))
    before = snapshot(world)
    try:
        with Server(app) as s, httpx.Client(base_url=s.url, timeout=60) as c:
            r = c.post("/sparql/update", data={"update": f"LOAD <{url}> INTO GRAPH <{codec.home_iri('paper_lab')}>"},
                       headers=AUTH)
            assert r.status_code == 400, r.text
            assert "LOAD" in r.json()["detail"] and "SECRET" not in r.text and "root:" not in r.text, r.text
    finally:
        app.state.query_runner.close()
        app.state.service_relay.close()
    assert len(hits) == 1, hits
    assert snapshot(world) == before


@pytest.fixture()
def results_endpoint() -> Iterator[str]:
    """A SPARQL endpoint on 127.0.0.1 whose every answer is one row, ?x = "from-the-endpoint"."""
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    body = (b'{"head": {"vars": ["x"]}, "results": {"bindings": '
            b'[{"x": {"type": "literal", "value": "from-the-endpoint"}}]}}')

    class Handler(BaseHTTPRequestHandler):
        def _answer(self) -> None:
            self.rfile.read(int(self.headers.get("content-length") or 0))
            self.send_response(200)
            self.send_header("content-type", "application/sparql-results+json")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        do_GET = do_POST = _answer  # noqa: N815 - the http.server hooks

        def log_message(self, *args: object) -> None:
            pass

    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}/sparql"
    srv.shutdown()
    srv.server_close()
    th.join(5)


@pytest.mark.parametrize("isolation", ["process", "thread"])
def test_an_allowed_service_answers_through_the_relay(world: World, results_endpoint: str, isolation: str) -> None:
    """What the allowed endpoint answers reaches the query (the relay passes whole answers on, with their length)."""
    from semantic_twin.sparql_guard import QueryLimits

    app = create_app(world, token=TOKEN, query_workers=1, isolation=isolation,
                     query_limits=QueryLimits(service_allow=(results_endpoint,)))
    try:
        with Server(app) as s, httpx.Client(base_url=s.url, timeout=60) as c:
            r = c.get("/sparql", params={"query": f"SELECT ?x WHERE {{ SERVICE <{results_endpoint}> {{ ?x ?p ?o }} }}"},
                      headers={"accept": "application/sparql-results+json"})
            assert r.status_code == 200, r.text
            assert [b["x"]["value"] for b in r.json()["results"]["bindings"]] == ["from-the-endpoint"]
    finally:
        app.state.query_runner.close()
        app.state.service_relay.close()


def test_connections_are_bounded(world: World) -> None:
    app = create_app(world, token=TOKEN, isolation="thread")
    with Server(app, Limits(max_connections=3)) as s:
        held = [socket.create_connection(("127.0.0.1", s.port)) for _ in range(3)]
        time.sleep(0.2)
        extra = socket.create_connection(("127.0.0.1", s.port))
        extra.settimeout(5)
        answer = extra.recv(1000)
        assert answer.startswith(b"HTTP/1.1 503") and b'"error":"ServiceUnavailable"' in answer
        for h in held:
            h.close()
        extra.close()
        time.sleep(0.2)
        with httpx.Client(base_url=s.url) as c:
            assert c.get("/health").status_code == 200


def test_worker_processes_see_every_acknowledged_write(client: httpx.Client) -> None:
    ask = "ASK { GRAPH ?g { <https://w3id.org/semantic-twin/home/paper_lab/seen_cup> ?p ?o } }"
    cup = {"id": "seen_cup", "class": "Cup", "pose": {"x": 3.0, "y": -3.3, "z": 0.75},
           "size": {"x": 0.08, "y": 0.08, "z": 0.1}}
    for _ in range(3):  # more rounds than workers: each worker's view must follow
        assert client.post("/objects", json=cup, headers=AUTH).status_code == 201
        assert client.get("/sparql", params={"query": ask}).json()["boolean"] is True
        assert client.delete("/objects/seen_cup", headers=AUTH).status_code == 204
        assert client.get("/sparql", params={"query": ask}).json()["boolean"] is False
