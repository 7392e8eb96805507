"""What `import semantic_twin` offers: the names users import, each the real object, nothing else by accident."""

from __future__ import annotations

import subprocess
import sys

import pytest

import semantic_twin

EXPECTED = {
    "World", "Listener", "Ontology", "Pose", "Size", "TwinObject", "Relations", "Room", "ID_PATTERN", "check_id",
    "Store", "EmbeddedStore", "RemoteStore", "open_store", "TwinClient", "ApiError", "AuthError",
    "Planner", "simulate", "FeasibilityResult",
    "TwinError", "InvalidIdError", "InvalidGeometryError", "InvalidQueryError", "InvalidStateError",
    "UnknownClassError", "UnknownHomeError", "UnknownObjectError", "DuplicateHomeError", "DuplicateObjectError",
    "SceneError", "StoreError", "WriteConflictError", "QueryTimeoutError", "OntologyError", "UnsafeInputError",
    "InvalidRobotStateError", "InvalidTimeError", "RobotState", "Event", "Subscription",
    "__version__",
}


def test_the_export_list() -> None:
    assert set(semantic_twin.__all__) == EXPECTED
    assert len(semantic_twin.__all__) == len(EXPECTED)


def test_every_export_is_the_object_its_module_defines() -> None:
    from semantic_twin import errors, tasks, world

    assert semantic_twin.World is world.World
    assert semantic_twin.Planner is tasks.Planner
    assert semantic_twin.UnknownHomeError is errors.UnknownHomeError
    for name in EXPECTED:
        assert getattr(semantic_twin, name) is not None, name
    assert issubclass(semantic_twin.WriteConflictError, semantic_twin.StoreError)


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'Wrold'"):
        semantic_twin.Wrold  # noqa: B018


def test_importing_the_package_loads_neither_the_web_layer_nor_rerun() -> None:
    code = ("import sys, semantic_twin; from semantic_twin import World; "
            "print(sorted(m for m in ('fastapi', 'rerun', 'api', 'uvicorn') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
