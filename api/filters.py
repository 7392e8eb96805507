"""The `/objects` query-string filters: parsed by hand, validated, and documented for OpenAPI."""

from __future__ import annotations

import math
from typing import Any

from fastapi import Request

from semantic_twin.ontology import STATE_NAMES
from semantic_twin.times import parse_time

from .errors import ApiError

# Parsed by hand rather than as 20 FastAPI Query parameters: FastAPI's per-parameter resolution was
# two thirds of the request's CPU time. They are documented in the OpenAPI schema all the same.
_STR_FILTERS = {"affordance": "class name, subclasses included (e.g. Heatable)",
                "class": "class name, subclasses included", "room": "room id", "inside": "object id",
                "onTopOf": "object id", "near": "object id"}
AT_DOC: dict[str, Any] = {"name": "at", "in": "query", "required": False,
                          "description": "RFC 3339 or epoch seconds: answer as the twin was then",
                          "schema": {"type": "string", "maxLength": 64}}
_BOOL_STATES = ("isOpen", "isToggledOn", "isFilled", "isSliced", "isDirty", "isCooked", "isPickedUp")
_ENUM_STATES = ("temperature", "fillLiquid")
FILTER_DOC: list[dict[str, Any]] = (
    [{"name": k, "in": "query", "required": False, "description": d, "schema": {"type": "string", "maxLength": 128}}
     for k, d in _STR_FILTERS.items()]
    + [{"name": k, "in": "query", "required": False, "description": f"objects whose state {k} is this (true/false)",
        "schema": {"type": "boolean"}} for k in _BOOL_STATES]
    + [{"name": k, "in": "query", "required": False, "description": f"objects whose state {k} is this value",
        "schema": {"type": "string", "maxLength": 128}} for k in _ENUM_STATES]
    + [{"name": "openness", "in": "query", "required": False, "description": "objects open this far (0 shut, 1 fully open)",
        "schema": {"type": "number", "minimum": 0, "maximum": 1}},
       {"name": "limit", "in": "query", "required": False, "description": "at most this many objects (none: all)",
        "schema": {"type": "integer", "minimum": 0, "maximum": 1000000}},
       {"name": "offset", "in": "query", "required": False,
        "description": "skip this many matching objects first (`total` counts before paging)",
        "schema": {"type": "integer", "minimum": 0, "maximum": 1000000, "default": 0}},
       AT_DOC]
)
_KNOWN = set(_STR_FILTERS) | set(STATE_NAMES) | {"limit", "offset", "at"}


def _bad_filter(detail: str) -> ApiError:
    return ApiError(422, "InvalidFilter", detail)


def parse_filters(request: Request) -> dict[str, Any]:
    """The /objects filters from the query string, validated (unknown or repeated names → 422)."""
    out: dict[str, Any] = {"state": {}}
    seen: set[str] = set()
    for name, value in request.query_params.multi_items():
        if name not in _KNOWN:
            raise ApiError(422, "UnknownFilter", f"unknown filter {name!r}; known: {', '.join(sorted(_KNOWN))}")
        if name in seen:
            raise _bad_filter(f"filter {name!r} given twice")
        seen.add(name)
        if len(value) > 128:
            raise _bad_filter(f"filter {name!r} is longer than 128 characters")
        if name in _STR_FILTERS:
            out[name] = value
        elif name == "at":
            out["at"] = parse_time(value, "at")
        elif name in _BOOL_STATES:
            v = value.lower()
            if v not in ("true", "false", "1", "0"):
                raise _bad_filter(f"state filter {name!r} takes true or false, not {value!r}")
            out["state"][name] = v in ("true", "1")
        elif name in _ENUM_STATES:
            out["state"][name] = value
        elif name == "openness":
            try:
                v = float(value)
            except ValueError:
                v = math.nan
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise _bad_filter(f"openness takes a number in [0, 1], not {value!r}")
            out["state"][name] = v
        else:  # limit, offset
            try:
                n = int(value)
            except ValueError:
                n = -1
            if not 0 <= n <= 1_000_000:
                raise _bad_filter(f"{name} takes an integer in [0, 1000000], not {value!r}")
            out[name] = n
    return out


__all__ = ["AT_DOC", "FILTER_DOC", "parse_filters"]
