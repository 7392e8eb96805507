"""The layers of docs/ARCHITECTURE.md, read from the imports: the core knows neither the web layer, Rerun nor the app."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WEB = ("api", "fastapi", "starlette", "uvicorn")
RERUN = ("rerun", "rerun_cli", "semantic_twin.viz")
APP = ("semantic_twin.app",)


def imports(path: Path) -> set[str]:
    """Absolute names of every module a file imports, at any depth (function-level imports included)."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    if path.name == "__init__.py":
        package = ".".join(path.relative_to(ROOT).parts[:-1])
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def _under(name: str, roots: tuple[str, ...]) -> bool:
    return any(name == r or name.startswith(r + ".") for r in roots)


def core_files() -> list[Path]:
    """The core: semantic_twin without app/ and viz/, and kinematics."""
    files = [p for p in (ROOT / "semantic_twin").rglob("*.py") if not {"app", "viz"} & set(p.parts)]
    return sorted(files + list((ROOT / "kinematics").rglob("*.py")))


def test_the_import_reader_sees_relative_and_nested_imports(tmp_path: Path) -> None:
    assert "semantic_twin.viz.live" in imports(ROOT / "semantic_twin" / "app" / "serve.py")
    assert "api.server" in imports(ROOT / "semantic_twin" / "app" / "serve.py")  # a function-level import
    assert "semantic_twin.world.image" in imports(ROOT / "semantic_twin" / "world" / "derivation.py")


@pytest.mark.parametrize("path", core_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_the_core_imports_neither_web_rerun_nor_app(path: Path) -> None:
    bad = sorted(n for n in imports(path) if _under(n, WEB + RERUN + APP))
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


@pytest.mark.parametrize("path", sorted((ROOT / "api").rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_the_web_layer_imports_neither_rerun_nor_app(path: Path) -> None:
    bad = sorted(n for n in imports(path) if _under(n, RERUN + APP))
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


@pytest.mark.parametrize("path", sorted((ROOT / "semantic_twin" / "viz").rglob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_views_import_no_web_layer(path: Path) -> None:
    bad = sorted(n for n in imports(path) if _under(n, WEB))
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def package_of(name: str) -> str | None:
    """The row of docs/ARCHITECTURE.md's import table a project module belongs to (None: outside the project)."""
    parts = name.split(".")
    if parts[0] in ("api", "kinematics"):
        return parts[0]
    if parts[0] != "semantic_twin" or len(parts) < 2 or parts[1].startswith("__"):
        return None
    top = ROOT / "semantic_twin" / parts[1]
    return f"semantic_twin.{parts[1]}" if top.is_dir() or top.with_suffix(".py").is_file() else None


def documented_imports() -> dict[str, set[str]]:
    """docs/ARCHITECTURE.md's table of what each package imports within the project."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    table = text.split("Within the project each package imports only these", 1)[1].split("\n\n", 2)[1]
    out: dict[str, set[str]] = {}
    for row in table.splitlines()[2:]:
        package, imports_ = (c.strip() for c in row.strip("|").split("|"))
        out[package.strip("`")] = set(re.findall(r"`([^`]+)`", imports_))
    return out


def actual_imports() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    files = [*(ROOT / "semantic_twin").rglob("*.py"), *(ROOT / "kinematics").rglob("*.py"), *(ROOT / "api").rglob("*.py")]
    for path in files:
        me = package_of(".".join(path.relative_to(ROOT).with_suffix("").parts))
        if me is None:
            continue  # semantic_twin/__init__.py: the public names, re-exported lazily
        out.setdefault(me, set()).update(p for n in imports(path) if (p := package_of(n)) not in (None, me))
    return out


def test_the_architecture_import_table_is_what_the_imports_are() -> None:
    documented, actual = documented_imports(), actual_imports()
    assert set(documented) == set(actual), "a package without a row, or a row without a package"
    for package, uses in actual.items():
        assert uses == documented[package], (f"{package} imports {sorted(uses)}; "
                                              f"docs/ARCHITECTURE.md says {sorted(documented[package])}")
