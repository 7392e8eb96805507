"""The OpenAPI a person uses: /docs and /redoc work offline, and the bearer scheme lets Swagger UI try writes."""

from __future__ import annotations

import re
from collections.abc import Iterator

import httpx
import pytest

from api.app import create_app
from api_fixtures import TOKEN, UvicornThread, api_ontology  # noqa: F401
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


def test_bodies_have_examples_and_filters_are_described(http: httpx.Client) -> None:
    spec = http.get("/openapi.json").json()
    schemas = spec["components"]["schemas"]
    for name in ("ObjectIn", "ObjectPatch", "HomeIn", "ThorIn"):
        assert schemas[name].get("examples"), name
    params = {p["name"]: p for p in spec["paths"]["/objects"]["get"]["parameters"]}
    undescribed = [n for n, p in params.items() if not p.get("description")]
    assert not undescribed, undescribed
    assert {"isOpen", "temperature", "openness", "limit", "offset"} <= set(params)
