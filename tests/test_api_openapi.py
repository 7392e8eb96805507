"""The OpenAPI a person uses: /docs and /redoc work offline, and the bearer scheme lets Swagger UI try writes."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from api.app import create_app
from api_fixtures import AUTH, TOKEN, UvicornThread, api_ontology  # noqa: F401
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World


@pytest.fixture(scope="module")
def http(api_ontology: Ontology) -> Iterator[httpx.Client]:  # noqa: F811
    world = World(EmbeddedStore(), api_ontology)
    world.load_bundled_scene("paper_lab")
    app = create_app(world, token=TOKEN, query_timeout_s=10.0)
    with UvicornThread(app) as server, httpx.Client(base_url=server.url, timeout=60) as c:
        yield c
    app.state.query_runner.close()
    world.close()


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_docs_pages_load_nothing_from_outside(http: httpx.Client, page: str) -> None:
    html = http.get(page).text
    external = re.findall(r"""(?:src|href)=["']?(https?://[^"' >]+)""", html) + re.findall(r"https?://cdn[^\"' ]*", html)
    assert not external, external
    assets = re.findall(r"""(?:src|href)=["']?(/[^"' >]+\.(?:js|css))""", html) + re.findall(r"""url: ?['"](/[^'"]+)""", html)
    scripts = [a for a in assets if a.endswith(".js")]
    assert scripts, html[:500]
    for asset in assets:
        r = http.get(asset)
        assert r.status_code == 200 and len(r.content) > 1000, asset


def test_bearer_scheme_on_writes(http: httpx.Client) -> None:
    spec = http.get("/openapi.json").json()
    assert spec["components"]["securitySchemes"]["bearer"] == {
        "type": "http", "scheme": "bearer", "description": spec["components"]["securitySchemes"]["bearer"]["description"]}
    paths = spec["paths"]
    for path, method in [("/objects", "post"), ("/objects/{oid}", "patch"), ("/objects/{oid}", "delete"),
                         ("/homes", "post"), ("/homes/{home}", "delete"), ("/sparql/update", "post")]:
        assert paths[path][method]["security"] == [{"bearer": []}], (method, path)
    assert {} in paths["/objects"]["get"]["security"]  # reads may go without a token
    assert {} in paths["/sparql"]["post"]["security"]  # a query sent by POST is a read
    assert paths["/health"]["get"]["security"] == []
    # What the Authorize button sends is what the server checks.
    r = http.post("/homes", json={"id": "via_docs"}, headers={"Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 201, r.text
    assert http.delete("/homes/via_docs").status_code == 401
    assert http.delete("/homes/via_docs", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 204


def _operations(spec: dict[str, Any]) -> Iterator[tuple[str, str, dict[str, Any]]]:
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            yield method.upper(), path, op


def _resolved(spec: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in schema:
        schema = spec["components"]["schemas"][schema["$ref"].rsplit("/", 1)[1]]
    return schema


def _examples(spec: dict[str, Any], media: dict[str, Any]) -> list[Any]:
    """Every example a media type of a request body gives: its own, or its schema's."""
    found = [media["example"]] if "example" in media else []
    found += [e["value"] for e in media.get("examples", {}).values()]
    schema = _resolved(spec, media.get("schema", {}))
    return found + schema.get("examples", []) + ([schema["example"]] if "example" in schema else [])


def _undescribed(schema: dict[str, Any], where: str) -> list[str]:
    """Properties of `schema` (and of the schemas inline in it) with no description, or one that only repeats the name."""
    missing = []
    for name, prop in schema.get("properties", {}).items():
        text = str(prop.get("description", "")).strip()
        if len(text) <= len(name) and text.lower().replace(" ", "") in ("", name.lower()):
            missing.append(f"{where}.{name}")
        missing += _undescribed(prop, f"{where}.{name}")
    for key in ("items", "additionalProperties"):
        if isinstance(schema.get(key), dict):
            missing += _undescribed(schema[key], f"{where}[]")
    for key in ("anyOf", "oneOf", "allOf"):
        for sub in schema.get(key, []):
            missing += _undescribed(sub, where)
    return missing


def test_every_request_body_has_an_example(http: httpx.Client) -> None:
    spec = http.get("/openapi.json").json()
    missing = [f"{method} {path} ({media_type})" for method, path, op in _operations(spec)
               for media_type, media in op.get("requestBody", {}).get("content", {}).items()
               if not _examples(spec, media)]
    assert not missing, "request bodies without an example:\n" + "\n".join(missing)


def test_every_parameter_and_field_is_described(http: httpx.Client) -> None:
    spec = http.get("/openapi.json").json()
    filters = {p["name"] for p in spec["paths"]["/objects"]["get"]["parameters"]}
    assert {"isOpen", "temperature", "openness", "limit", "offset", "at"} <= filters
    missing = []
    for method, path, op in _operations(spec):
        missing += [f"{method} {path} parameter {p['name']}" for p in op.get("parameters", [])
                    if not p.get("description")]
        for media in op.get("requestBody", {}).get("content", {}).values():
            missing += _undescribed(media.get("schema", {}), f"{method} {path} body")
        for code, answer in op["responses"].items():
            for media in answer.get("content", {}).values():
                missing += _undescribed(media.get("schema", {}), f"{method} {path} {code}")
    for name, schema in spec["components"]["schemas"].items():
        missing += _undescribed(schema, name)
    assert not missing, f"{len(missing)} parameters and fields without a description:\n" + "\n".join(missing)


_GENERIC = {"", "Successful Response", "Validation Error"}


def test_every_operation_declares_its_answers(http: httpx.Client) -> None:
    """One success code with a described schema per media type, and the error codes the request can meet."""
    spec = http.get("/openapi.json").json()
    problems = []
    if "HTTPValidationError" in spec["components"]["schemas"]:
        problems.append("FastAPI's HTTPValidationError is declared, but every 422 answers {error, detail}")
    for method, path, op in _operations(spec):
        answers = op["responses"]
        success = [c for c in answers if c.startswith("2")]
        if len(success) != 1 or not any(c[0] in "45" for c in answers):
            problems.append(f"{method} {path}: answers only {sorted(answers)}")
        for code, answer in answers.items():
            if answer.get("description", "") in _GENERIC:
                problems.append(f"{method} {path} {code}: no description of its own")
            content = answer.get("content", {})
            if code != "204" and (not content or not all(m.get("schema") for m in content.values())):
                problems.append(f"{method} {path} {code}: no media type with a schema")
            if code[0] in "45" and _resolved(spec, content.get("application/json", {}).get("schema", {})) \
                    is not spec["components"]["schemas"]["ErrorOut"]:
                problems.append(f"{method} {path} {code}: not the {{error, detail}} shape")
        content = op.get("requestBody", {}).get("content", {})
        needed = {"413", "415"} if content else set()
        if "application/json" in content:
            needed.add("422")  # a JSON body that breaks its schema
        if op.get("security") == [{"bearer": []}]:
            needed |= {"401", "403"}
        if "requestBody" not in op and "415" in answers:
            problems.append(f"{method} {path}: takes no body, so never answers 415")
        if method == "GET" and "409" in answers:
            problems.append(f"{method} {path}: a read never conflicts (409)")
        if not needed <= set(answers):
            problems.append(f"{method} {path}: does not declare {sorted(needed - set(answers))}")
    assert not problems, "\n".join(problems)


# Path values for posting the examples, in the schema's order: the examples of POST /homes and POST
# /homes/{home}/objects create `flat2` and its `cup9` that the later operations under `/homes/{home}` use.
_PATH_VALUES = {"home": "flat2", "oid": "cup9", "rid": "tiago", "cid": "c1"}
_PATH_OVERRIDES = {("PUT", "/homes/{home}/scene"): {"home": "flat3"},  # the example scene is home flat3
                   ("PUT", "/homes/{home}/thor"): {"home": "empty_home"},  # THOR imports into an empty home
                   ("PUT", "/homes/{home}/robots/{rid}/state"): {"home": "paper_lab"},
                   ("POST", "/homes/{home}/robots/{rid}/commands"): {"home": "paper_lab"},
                   ("POST", "/homes/{home}/robots/{rid}/commands/{cid}/report"): {"home": "paper_lab"}}


@pytest.fixture
def fresh(api_ontology: Ontology) -> Iterator[httpx.Client]:  # noqa: F811
    """A server of its own over a fresh paper lab, with the write token: the examples change its world."""
    world = World(EmbeddedStore(), api_ontology)
    world.load_bundled_scene("paper_lab")
    app = create_app(world, token=TOKEN, query_timeout_s=10.0)
    with UvicornThread(app) as server, httpx.Client(base_url=server.url, timeout=60, headers=AUTH) as c:
        yield c
    app.state.query_runner.close()
    world.close()


def test_every_example_is_accepted(fresh: httpx.Client) -> None:
    """Each request body example, sent to its operation, gets the operation's declared success code."""
    spec = fresh.get("/openapi.json").json()
    assert fresh.post("/homes", json={"id": "empty_home"}).status_code == 201
    refused, sent = [], 0
    for method, path, op in _operations(spec):
        for media_type, media in op.get("requestBody", {}).get("content", {}).items():
            values = {**_PATH_VALUES, **_PATH_OVERRIDES.get((method, path), {})}
            url = re.sub(r"{(\w+)}", lambda m: values[m.group(1)], path)
            for example in _examples(spec, media):
                if media_type == "application/json":
                    r = fresh.request(method, url, json=example)
                elif media_type == "application/x-www-form-urlencoded":
                    r = fresh.request(method, url, data=example)
                else:
                    r = fresh.request(method, url, content=example, headers={"Content-Type": media_type})
                sent += 1
                success = next(c for c in op["responses"] if c.startswith("2"))
                if str(r.status_code) != success:
                    refused.append(f"{method} {url} ({media_type}) {example!r}: {r.status_code} {r.text[:300]}")
    assert sent >= 15
    assert not refused, "\n".join(refused)
