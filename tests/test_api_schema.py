"""Schemathesis over the OpenAPI schema of a running server: no generated request gets a 5xx."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error

from api.app import create_app
from api_fixtures import *  # noqa: F401,F403
from api_fixtures import AUTH, TOKEN, Api, UvicornThread, make_world

EXAMPLES = 30
# Generated whole scenes and whole-home deletes cost seconds a case (a load derives every object); their
# refusals are each tested in tests/test_api_homes.py with the store compared quad for quad.
WHOLE_HOME_WRITES = {("POST", "/homes"), ("PUT", "/homes/{home}/scene"), ("PUT", "/homes/{home}/thor"),
                     ("DELETE", "/homes/{home}")}


@pytest.fixture(scope="module", params=["embedded", "remote"])
def fuzz_api(request: pytest.FixtureRequest, api_ontology) -> Iterator[Api]:
    world = make_world(request.param, api_ontology, request)
    app = create_app(world, token=TOKEN, query_timeout_s=2.0)
    with UvicornThread(app) as server:
        yield Api(server.url, world, request.param, app)
    world.close()


def test_no_server_errors(fuzz_api: Api) -> None:
    """Every operation, EXAMPLES generated cases each (positive and negative), with the write token."""
    schema = schemathesis.openapi.from_url(fuzz_api.url + "/openapi.json")
    failures: list[str] = []
    operations = 0
    for result in schema.get_all_operations():
        operation = result.ok()
        if (operation.method.upper(), operation.path) in WHOLE_HOME_WRITES:
            continue  # creating, loading and deleting whole homes: tests/test_api_homes.py attacks each one
        operations += 1
        strategy = (operation.as_strategy(generation_mode=schemathesis.GenerationMode.POSITIVE)
                    | operation.as_strategy(generation_mode=schemathesis.GenerationMode.NEGATIVE))

        @given(case=strategy)
        @settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), database=None)
        def check(case) -> None:
            case.headers = {**(case.headers or {}), **AUTH}
            case.call_and_validate(base_url=fuzz_api.url, checks=[not_a_server_error], timeout=30)

        try:
            check()
        except Exception as exc:  # collect them all, then fail with every operation's first failure
            failures.append(f"{operation.method.upper()} {operation.path}: {str(exc)[:2000]}")
    assert operations >= 20
    assert not failures, "\n\n".join(failures)
