"""Every Python and shell snippet of README.md and docs/*.md runs as a newcomer would run it, and says what it does.

Python blocks of one document run in order in one namespace; an expression whose comment is a Python
literal (`x  # ['microwave']`, or the literal before ` — `) must equal it. Shell lines run from a scratch
directory holding `.venv`, `tests`, `examples` and `bench` links, with the documented ports and paths
mapped to free ones; servers (`semantic-twin serve`, `oxigraph serve`) run in the background until their
block ends. What cannot run here is listed in SKIP_COMMANDS with the reason.
"""

from __future__ import annotations

import ast
import os
import re
import shlex
import shutil
import subprocess
import sys
import tokenize
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from servers import free_port, listening, stop, wait_until

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
VENV = ROOT / ".venv" if (ROOT / ".venv" / "bin").is_dir() else Path(sys.prefix)
LANGUAGES = {"python", "sh", "text"}
# Command prefixes that are not run, and why.
SKIP_COMMANDS = {
    ".venv/bin/python -m pytest": "a test command: this suite is what it runs",
    ".venv/bin/python bench/": "a benchmark (minutes of CPU); its figures and commands are in docs/BENCHMARKS.md",
    "apt-get update": "installs Debian packages as root; .ci/run runs it and tests/test_readme.py checks it is "
                      "the README's",
    ".venv/bin/rerun --headless": "the headless viewer needs a GPU context; tests/test_rerun_live.py runs these "
                                  "steps against one and skips when it cannot start",
}
INSTALL = re.compile(r"^python3 -m venv \.venv && \.venv/bin/pip install [^&]+&& ")  # this environment is that install
TIMEOUT_S = 300


@dataclass(frozen=True)
class Block:
    """One fenced code block of a document."""

    doc: Path
    line: int
    lang: str
    text: str

    @property
    def name(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def blocks(doc: Path) -> list[Block]:
    """The fenced blocks of a Markdown file, with their language tag."""
    out, lines = [], doc.read_text().splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("```"):
            lang, start, body = lines[i][3:].strip(), i + 1, []
            i += 1
            while not lines[i].startswith("```"):
                body.append(lines[i])
                i += 1
            out.append(Block(doc, start, lang, "\n".join(body)))
        i += 1
    return out


ALL = [b for d in DOCS for b in blocks(d)]


def test_every_block_says_its_language() -> None:
    untagged = [f"{b.name} ({b.lang or 'no tag'})" for b in ALL if b.lang not in LANGUAGES]
    assert not untagged, f"tag each block python, sh or text: {untagged}"


# --- Python ----------------------------------------------------------------------------------


def stated(line: str) -> tuple[bool, Any]:
    """The result a line's trailing comment states, if the comment is a Python literal."""
    if "#" not in line:
        return False, None
    try:
        tokens = list(tokenize.generate_tokens(iter([line + "\n"]).__next__))
    except (tokenize.TokenError, SyntaxError):  # the last line of a multi-line statement
        return False, None
    comments = [t.string for t in tokens if t.type == tokenize.COMMENT]
    if not comments:
        return False, None
    text = comments[-1][1:].strip()
    for candidate in (text, text.split(" — ")[0].strip()):
        try:
            return True, ast.literal_eval(candidate)
        except (ValueError, SyntaxError):
            continue
    return False, None


def run_python(block: Block, namespace: dict[str, Any], port_map: dict[str, str]) -> None:
    """Run a block statement by statement; check each expression against the literal its comment states."""
    source = map_ports(block.text, port_map)
    lines = source.splitlines()
    for stmt in ast.parse(source).body:
        code = compile(ast.Module([stmt], []), f"{block.name}+{stmt.lineno}", "exec")
        if isinstance(stmt, ast.Expr):
            value = eval(compile(ast.Expression(stmt.value), block.name, "eval"), namespace)  # noqa: S307
            has, want = stated(lines[stmt.end_lineno - 1]) if stmt.end_lineno else (False, None)
            if has:
                assert value == want, f"{block.name}+{stmt.lineno - 1}: {ast.unparse(stmt)} is {value!r}, the doc says {want!r}"
        else:
            exec(code, namespace)  # noqa: S102


def kinematics_exports_missing() -> bool:
    import kinematics

    return not all(hasattr(kinematics, name) for name in ("TiagoModel", "solve_ik"))


# --- shell -----------------------------------------------------------------------------------


def commands(text: str) -> list[str]:
    """Shell lines with continuations joined and blank lines dropped."""
    return [c for c in re.sub(r"\\\n\s*", " ", text).splitlines() if c.strip()]


def map_ports(text: str, port_map: dict[str, str]) -> str:
    """The text with every documented 127.0.0.1 port replaced by its free stand-in."""
    return re.sub(r"127\.0\.0\.1:(\d+)", lambda m: f"127.0.0.1:{port_map.setdefault(m.group(1), str(free_port()))}",
                  text)


def seed_classification(data_dir: Path, warm: Path) -> None:
    """Give a data directory the classification cache a first start would compute (HermiT takes seconds)."""
    (data_dir / "cache").mkdir(parents=True, exist_ok=True)
    for f in warm.glob("classification-*.json"):
        shutil.copy(f, data_dir / "cache" / f.name)


@dataclass
class Shell:
    """Runs a document's shell lines in a scratch directory, servers in the background."""

    cwd: Path
    port_map: dict[str, str]
    background: list[subprocess.Popen]
    warm: Path

    def run(self, line: str, where: str) -> None:
        words = shlex.split(map_ports(line, self.port_map), comments=True)
        env = dict(os.environ, RERUN_ANALYTICS="0")
        env.pop("SEMANTIC_TWIN_TOKEN", None)
        while words and re.match(r"^[A-Z_]+=", words[0]):
            key, value = words.pop(0).split("=", 1)
            env[key] = value
        if words and words[-1] == "&":
            words.pop()
        words = [w.replace("/srv/twin", str(self.cwd / "srv-twin")).replace("/tmp/x", str(self.cwd / "tmp-x"))
                 for w in words]
        if "--data" in words:
            seed_classification(self.cwd / words[words.index("--data") + 1], self.warm)
        if "--port" in words:  # a documented port, mapped like the ones in URLs
            i = words.index("--port") + 1
            words[i] = self.port_map.setdefault(words[i], str(free_port()))
        if words[:1] == ["curl"]:
            words[1:1] = ["-sS", "--fail-with-body", "--max-time", "60"]
        if words[0].endswith("semantic-twin") and words[1:2] == ["serve"]:
            if "--port" not in words:
                words += ["--port", self.port_map.setdefault("8000", str(free_port()))]
            port = int(words[words.index("--port") + 1])
            self._start(words, env, port, where)
        elif words[0].endswith("oxigraph") and words[1:2] == ["serve"]:
            self._start(words, env, int(words[words.index("--bind") + 1].rsplit(":", 1)[1]), where)
        else:
            done = subprocess.run(words, cwd=self.cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
            assert done.returncode == 0, f"{where}: {line}\nexit {done.returncode}\n{done.stdout}\n{done.stderr}"

    def _start(self, words: list[str], env: dict[str, str], port: int, where: str) -> None:
        proc = subprocess.Popen(words, cwd=self.cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        self.background.append(proc)
        wait_until(lambda: listening(port), proc, f"{where}: {' '.join(words)}", timeout=180)

    def stop(self) -> None:
        for proc in reversed(self.background):
            stop(proc, timeout=20)
        self.background.clear()


def skip_reason(line: str) -> str | None:
    return next((why for prefix, why in SKIP_COMMANDS.items() if line.strip().startswith(prefix)), None)


@pytest.fixture(scope="module")
def warm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A classification cache, computed once for the module."""
    from semantic_twin.ontology import Ontology

    cache = tmp_path_factory.mktemp("classification")
    Ontology.bundled(cache_dir=cache)
    return cache


@pytest.fixture
def scratch(tmp_path: Path, warm: Path) -> Iterator[Path]:
    """A directory where `.venv/bin/…`, `tests/…`, `examples/…` and `bench/…` resolve as in a checkout."""
    (tmp_path / ".venv").symlink_to(VENV)
    for name in ("tests", "examples", "bench", "ontology"):
        (tmp_path / name).symlink_to(ROOT / name)
    seed_classification(tmp_path / "data", warm)  # World.open(Path("data")) in a snippet
    yield tmp_path


def test_every_skipped_command_is_documented_somewhere() -> None:
    lines = [c for b in ALL if b.lang == "sh" for c in commands(b.text)]
    for prefix in SKIP_COMMANDS:
        assert any(c.strip().startswith(prefix) for c in lines), f"SKIP_COMMANDS entry {prefix!r} matches nothing"


@pytest.mark.parametrize("doc", [d for d in DOCS if any(b.lang in ("python", "sh") for b in blocks(d))],
                         ids=lambda d: str(d.relative_to(ROOT)))
def test_the_snippets_of(doc: Path, scratch: Path, warm: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(scratch)
    monkeypatch.delenv("SEMANTIC_TWIN_TOKEN", raising=False)
    port_map: dict[str, str] = {}
    namespace: dict[str, Any] = {"__name__": "__doc_snippets__"}
    skipped: list[str] = []
    doc_server = Shell(scratch, port_map, [], warm)
    try:
        for block in blocks(doc):
            if block.lang == "python":
                if "from kinematics import" in block.text and kinematics_exports_missing():
                    skipped.append(f"{block.name}: the kinematics exports land with issue 13's kinematics branch")
                    continue
                if "127.0.0.1:8000" in block.text and "8000" not in port_map:
                    # The block talks to a running server: start the one the README starts.
                    doc_server.run("SEMANTIC_TWIN_TOKEN=secret .venv/bin/semantic-twin serve --data served",
                                   block.name)
                run_python(block, namespace, port_map)
            elif block.lang == "sh":
                shell = Shell(scratch, port_map, [], warm)
                try:
                    for line in commands(block.text):
                        line = INSTALL.sub("", line)
                        why = skip_reason(line)
                        if why:
                            skipped.append(f"{block.name}: {line.split('  #')[0].strip()}: {why}")
                            continue
                        shell.run(line, block.name)
                finally:
                    shell.stop()
    finally:
        doc_server.stop()
        world = namespace.get("world")
        if hasattr(world, "close"):
            world.close()
    for note in skipped:  # shown with -rP; every reason is in SKIP_COMMANDS or above
        print("not run:", note)
