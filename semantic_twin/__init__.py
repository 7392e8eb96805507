"""Semantic digital twin of a home and its TIAGo robot.

    from semantic_twin import World
    world = World.open()                      # in memory; World.open("data") keeps it on disk
    world.load_bundled_scene("paper_lab")
    [a.id for a in world.heaters_for("paper_lab", "cup")]   # ['microwave']

The names below are imported on first use, so `import semantic_twin` stays cheap.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("semantic-twin")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

_EXPORTS = {
    "World": "world", "Listener": "world",
    "Ontology": "ontology",
    "Pose": "objects", "Size": "objects", "TwinObject": "objects", "Relations": "objects",
    "ID_PATTERN": "objects", "check_id": "objects",
    "Room": "codec",
    "Store": "store", "EmbeddedStore": "store", "RemoteStore": "store", "open_store": "store_url",
    "TwinClient": "client", "ApiError": "client", "AuthError": "client",
    "Planner": "tasks", "simulate": "tasks", "FeasibilityResult": "tasks",
    "TwinError": "errors", "InvalidIdError": "errors", "InvalidGeometryError": "errors",
    "InvalidQueryError": "errors", "InvalidStateError": "errors", "UnknownClassError": "errors",
    "UnknownHomeError": "errors", "UnknownObjectError": "errors", "DuplicateHomeError": "errors",
    "DuplicateObjectError": "errors", "SceneError": "errors", "StoreError": "errors",
    "WriteConflictError": "errors", "QueryTimeoutError": "errors", "OntologyError": "errors",
    "UnsafeInputError": "errors", "InvalidRobotStateError": "errors", "InvalidTimeError": "errors",
    "RobotState": "robot_state", "Event": "events", "Subscription": "events",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'semantic_twin' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
