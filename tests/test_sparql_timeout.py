"""The SPARQL time limit: a runaway query answers 503 with a message while other requests keep being served."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import httpx
import pytest

from api.app import create_app
from api_fixtures import *  # noqa: F401,F403
from api_fixtures import Api, UvicornThread, make_world
from semantic_twin.sparql_guard import QueryLimits

LIMIT_S = 1.0
STREAMING = "SELECT * WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"          # rows from the start, ~5e10 of them
AGGREGATE = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f }"      # no row until ~1.4e7 joins are done


@pytest.fixture(scope="module", params=["embedded", "remote"])
def slow_api(request: pytest.FixtureRequest, api_ontology) -> Iterator[Api]:
    world = make_world(request.param, api_ontology, request)
    app = create_app(world, token=None, query_timeout_s=LIMIT_S, max_abandoned_queries=2)
    with UvicornThread(app) as server:
        yield Api(server.url, world, request.param, app)
    world.close()


def _slow_while_fast(api: Api, query: str) -> tuple[httpx.Response, float, int, int]:
    """Send the slow query and, while it runs, fast REST and SPARQL requests; how many of each were served first."""
    out: dict[str, object] = {}

    def slow() -> None:
        t = time.monotonic()
        with api.client() as c:
            out["resp"] = c.get("/sparql", params={"query": query})
        out["dt"] = time.monotonic() - t
        out["end"] = time.monotonic()

    th = threading.Thread(target=slow)
    th.start()
    rest: list[float] = []
    sparql: list[float] = []
    with api.client() as c:
        time.sleep(0.1)  # let the slow query go first
        while th.is_alive() and len(rest) < 40:
            assert c.get("/objects/cup").status_code == 200
            rest.append(time.monotonic())
            r = c.get("/sparql", params={"query": "ASK { ?s a ?t }", "home": "paper_lab"})
            assert r.status_code == 200
            sparql.append(time.monotonic())
            time.sleep(0.02)
    th.join(60)
    assert not th.is_alive(), "the slow query was never answered"
    # Served meanwhile = answered before the slow query's answer arrived (an outcome, not a speed).
    end = out["end"]
    served = (sum(1 for done in rest if done < end), sum(1 for done in sparql if done < end))  # type: ignore[operator]
    return out["resp"], out["dt"], *served  # type: ignore[return-value]


def _served(api: Api, rest: int, sparql: int) -> None:
    """The twin kept serving while the slow query ran: REST always; SPARQL too where our own workers run it.

    On the remote backend a fast query waits on the SPARQL server itself, which is busy with the
    runaway join on a shared 2-core machine: whether it answers in time is that server's scheduling.
    """
    assert rest >= 1
    if api.backend == "embedded":
        assert sparql >= 1


def _wait_idle(api: Api, timeout: float) -> None:
    """Wait until no abandoned evaluation is running; fail if one still runs after `timeout`."""
    runner = api.app.state.query_runner
    t = time.monotonic()
    while runner.abandoned and time.monotonic() - t < timeout:
        time.sleep(0.05)
    assert runner.abandoned == 0


def test_streaming_query_is_cancelled(slow_api: Api) -> None:
    resp, dt, rest, sparql = _slow_while_fast(slow_api, STREAMING)
    assert resp.status_code == 503, resp.text[:300]
    assert "time limit" in resp.json()["detail"] and resp.headers.get("retry-after")
    assert dt >= LIMIT_S  # answered by the deadline, not before it
    _served(slow_api, rest, sparql)
    if slow_api.backend == "embedded":
        # The evaluation itself stopped: ~5e10 rows never finish on their own, so reaching idle at all
        # proves the deadline aborted pyoxigraph's serialiser (the bound is generous on purpose).
        _wait_idle(slow_api, 30.0)


def test_aggregate_query_answers_503_and_finishes_in_background(slow_api: Api) -> None:
    resp, dt, rest, sparql = _slow_while_fast(slow_api, AGGREGATE)
    assert resp.status_code == 503, resp.text[:300]
    assert "time limit" in resp.json()["detail"]
    assert dt >= LIMIT_S
    _served(slow_api, rest, sparql)
    _wait_idle(slow_api, 90.0)


def test_runaway_queries_answer_503_and_the_endpoint_recovers(slow_api: Api) -> None:
    """Two runaway aggregates at once both get 503; once they end, queries are answered again."""
    results: list[int] = []

    def slow() -> None:
        with slow_api.client() as c:
            results.append(c.get("/sparql", params={"query": AGGREGATE}).status_code)

    threads = [threading.Thread(target=slow) for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(30)
    assert results == [503, 503]
    _wait_idle(slow_api, 90.0)
    with slow_api.client() as c:
        assert c.get("/sparql", params={"query": "ASK {}"}).status_code == 200


def test_abandoned_evaluations_are_capped(api_ontology) -> None:
    """The in-memory store's bound: while `max_abandoned` evaluations it cannot stop still run, every new
    query gets 503 at once (REST is unaffected); when they end, queries are answered again.

    The evaluations are held deterministically: each waits on an allowed SERVICE endpoint that accepts
    and never answers, until the test closes those connections.
    """
    hang = socket.socket()
    hang.bind(("127.0.0.1", 0))
    hang.listen(8)
    hang.settimeout(30)  # accept() fails rather than hangs if no call arrives
    endpoint = f"http://127.0.0.1:{hang.getsockname()[1]}/sparql"
    world = make_world("embedded", api_ontology, None)  # type: ignore[arg-type]
    app = create_app(world, token=None, query_timeout_s=LIMIT_S, max_abandoned_queries=2,
                     query_limits=QueryLimits(service_allow=(endpoint,), service_read_timeout_s=120.0))
    runner = app.state.query_runner
    held: list[socket.socket] = []
    try:
        with UvicornThread(app) as server, httpx.Client(base_url=server.url, timeout=30) as c:
            query = f"SELECT * WHERE {{ SERVICE <{endpoint}> {{ ?s ?p ?o }} }}"
            for _ in range(2):
                r = c.get("/sparql", params={"query": query})
                assert r.status_code == 503 and "time limit" in r.json()["detail"], r.text
                held.append(hang.accept()[0])  # the relay's call of this evaluation, held open
            assert runner.abandoned == 2
            r = c.get("/sparql", params={"query": "ASK {}"})
            assert r.status_code == 503 and "cancelled queries" in r.json()["detail"], r.text
            assert c.get("/objects/cup").status_code == 200
            for s in held:
                s.close()  # the endpoint goes away: the held evaluations fail and end
            t = time.monotonic()
            while runner.abandoned and time.monotonic() - t < 60:
                time.sleep(0.05)
            assert runner.abandoned == 0
            assert c.get("/sparql", params={"query": "ASK {}"}).status_code == 200
    finally:
        for s in held:
            s.close()
        hang.close()
        world.close()
