"""The OpenAPI a person uses: a bearer security scheme (Swagger UI's Authorize button), the `{error, detail}`
schema every error answer refers to, and the docs pages' assets.

Swagger UI and ReDoc load their scripts from the `fastapi_offline` package, served by this app, so `/docs`
and `/redoc` work without internet.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI

from .errors import ERROR_SCHEMA
from .models import ErrorOut

BEARER = "bearer"
_WRITES = {"put", "patch", "delete"}


_POSTED_READS = ("/sparql", "/tasks/feasibility", "/tasks/simulate")  # a simulate with commit needs the write right


def _is_write(method: str, path: str) -> bool:
    """Whether an operation needs a token (a query or a plan sent by POST is a read)."""
    return method in _WRITES or (method == "post" and not path.endswith(_POSTED_READS))


def complete_openapi(app: FastAPI) -> None:
    """Declare in the app's OpenAPI the error schema and the bearer token: writes require it, reads accept it."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = build()
        components = schema.setdefault("components", {})
        components.setdefault("schemas", {})[ERROR_SCHEMA] = ErrorOut.model_json_schema(
            ref_template="#/components/schemas/{model}", mode="serialization")
        components.setdefault("securitySchemes", {})[BEARER] = {
            "type": "http", "scheme": "bearer",
            "description": "the server's --token, or a scoped token from --tokens (docs/api.md, Auth)"}
        for path, ops in schema["paths"].items():
            for method, op in ops.items():
                if path == "/health":
                    op["security"] = []
                elif _is_write(method, path):
                    op["security"] = [{BEARER: []}]
                else:
                    op["security"] = [{BEARER: []}, {}]  # anonymous reads are allowed unless tokens scope them
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


__all__ = ["complete_openapi"]
