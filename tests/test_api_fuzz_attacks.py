"""Property-based attacks: generated SPARQL and REST inputs, and schemathesis's stateful mode. No answer is a
5xx other than a deliberate 503, and a refused request leaves the store exactly as it was."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from api.app import create_app
from api_fixtures import AUTH, TOKEN, UvicornThread, api_ontology, snapshot  # noqa: F401
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World

# derandomize: the same generated cases on every run, so a pass here is a pass in CI (no flaky fuzz)
FUZZ = settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck), database=None,
                derandomize=True)


@pytest.fixture(scope="module")
def served(api_ontology: Ontology, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, World]]:  # noqa: F811
    # On disk, as `serve` runs: queries go to killable worker processes. In memory they would run on
    # threads, where a generated runaway join is abandoned at its deadline but keeps running and
    # allocating (one such case took the test process to 24 GB and the OOM killer).
    world = World(EmbeddedStore(tmp_path_factory.mktemp("fuzz") / "store"), api_ontology)
    world.load_bundled_scene("paper_lab")
    app = create_app(world, token=TOKEN, query_timeout_s=2.0)
    with UvicornThread(app) as server:
        yield server.url, world
    world.close()


def _check(r: httpx.Response, before: frozenset, world: World) -> None:
    assert r.status_code < 500 or r.status_code == 503, (r.status_code, r.text[:500])
    if r.status_code >= 400:
        assert r.headers["content-type"].startswith("application/json") and {"error", "detail"} <= set(r.json())
        assert snapshot(world) == before, r.text[:300]


# SPARQL-ish token soup: keywords, brackets (deep runs of them too), IRIs, strings, comments, SERVICE, LOAD.
_PIECES = st.sampled_from([
    "SELECT", "*", "ASK", "CONSTRUCT", "WHERE", "{", "}", "(", ")", "[", "]", "?s", "?p", "?o", ".", ";", ",",
    "FILTER", "OPTIONAL", "UNION", "MINUS", "GRAPH", "SERVICE", "SILENT", "LOAD", "INTO", "DROP", "CLEAR",
    "INSERT", "DELETE", "DATA", "COUNT", "||", "&&", "!", "/", "|", "^", "+", "<http://127.0.0.1:9/x>",
    "<https://w3id.org/semantic-twin/home/paper_lab>", "<https://w3id.org/semantic-twin/home/paper_lab/cup>",
    '"}{)("', "'''#'''", "# {{{\n", ":Cup", "a", "1", "true", "LIMIT", "VALUES", "BIND", "AS",
])
_DEEP = st.builds(lambda o, n: o * n, st.sampled_from(["(", "{", "[", "{ SELECT * WHERE ", "OPTIONAL {"]),
                  st.integers(50, 5000))
SPARQL = st.lists(st.one_of(_PIECES, _PIECES, _PIECES, _DEEP), max_size=40).map(" ".join)


@FUZZ
@given(text=SPARQL)
def test_fuzzed_sparql(served: tuple[str, World], text: str) -> None:
    url, world = served
    before = snapshot(world)
    with httpx.Client(base_url=url, timeout=30) as c:
        _check(c.post("/sparql", content=text.encode(), headers={"Content-Type": "application/sparql-query"}),
               before, world)
        r = c.post("/sparql/update", content=text.encode(), headers={"Content-Type": "application/sparql-update", **AUTH})
        assert r.status_code < 500, (r.status_code, r.text[:500])
        if r.status_code >= 400:
            assert snapshot(world) == before


_JSON = st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=20),
                     lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=5),
                     max_leaves=20)
_OBJECTISH = st.fixed_dictionaries({}, optional={
    "id": st.text(max_size=12) | st.just("fuzz_cup"), "class": st.sampled_from(["Cup", "Nope", "", "Fridge"]),
    "pose": st.dictionaries(st.sampled_from(["x", "y", "z", "yaw"]),
                            st.floats() | st.integers(-10**6, 10**6) | st.text(max_size=3)),
    "size": st.dictionaries(st.sampled_from(["x", "y", "z"]), st.floats() | st.just(1e-320) | st.just(-1)),
    "state": st.dictionaries(st.text(max_size=10), _JSON, max_size=3), "mass": st.floats(), "label": _JSON,
})


@FUZZ
@given(body=st.one_of(_OBJECTISH, _JSON), ctype=st.sampled_from(["application/json", "text/plain", ""]),
       oid=st.sampled_from(["cup", "fridge", "nope", "x" * 129]))
def test_fuzzed_rest_writes(served: tuple[str, World], body: object, ctype: str, oid: str) -> None:
    url, world = served
    import json

    try:
        raw = json.dumps(body).encode()
    except ValueError:
        raw = b"{"
    before = snapshot(world)
    headers = {**AUTH, **({"Content-Type": ctype} if ctype else {})}
    with httpx.Client(base_url=url, timeout=30) as c:
        r = c.post("/objects", content=raw, headers=headers)
        if r.status_code == 201:
            assert c.delete(f"/objects/{r.json()['id']}", headers=AUTH).status_code == 204
        else:
            _check(r, before, world)
        before = snapshot(world)
        r = c.patch(f"/objects/{oid}", content=raw, headers=headers)
        if r.status_code >= 400:
            _check(r, before, world)
        assert r.status_code < 500


def test_stateful_fuzz(served: tuple[str, World]) -> None:
    """schemathesis's state machine over the linked object operations (create → get / patch / delete)."""
    url, world = served
    # The object operations only: generated whole-home loads, imports and task executions cost seconds
    # and memory a case (tests/test_api_homes.py and the robot-link tests attack those).
    schema = schemathesis.openapi.from_url(url + "/openapi.json").include(path_regex=r"^/homes/\{home\}/objects")
    machine = schema.as_state_machine()

    class Attack(machine):  # type: ignore[misc, valid-type]
        def before_call(self, case):  # type: ignore[no-untyped-def]
            case.headers = {**(case.headers or {}), **AUTH}
            self._before = snapshot(world)

        def validate_response(self, response, case, **kwargs):  # type: ignore[no-untyped-def]
            assert response.status_code < 500 or response.status_code == 503, (case.method, case.path,
                                                                                response.status_code)
            if response.status_code >= 400:
                assert snapshot(world) == self._before, (case.method, case.path, response.status_code)

        def get_call_kwargs(self, case):  # type: ignore[no-untyped-def]
            return {"base_url": url, "timeout": 30}

    Attack.run(settings=settings(max_examples=8, stateful_step_count=5, deadline=None,
                                 suppress_health_check=list(HealthCheck), database=None, derandomize=True))
