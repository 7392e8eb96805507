"""The command line a newcomer meets: --version, one-line refusals, the start-up line, no Java, no viewer."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from servers import free_port, stop

import semantic_twin
from semantic_twin.app.cli import main

CLI = [sys.executable, "-m", "semantic_twin.app.cli"]


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"semantic-twin {semantic_twin.__version__}"


@pytest.mark.parametrize("argv, says", [
    (["serve", "--port", "99999"], "a port is a number from 1 to 65535, not '99999'"),
    (["serve", "--query-timeout", "-1"], "a time limit is a positive number of seconds, not '-1'"),
    (["demo", "--rrd", "/no/such/dir/twin.rrd"], "directory /no/such/dir does not exist"),
    (["demo", "--no-rrd", "--serve-web"], "cannot go with --no-rrd"),
    (["demo", "--no-rrd", "--view"], "cannot go with --no-rrd"),
])
def test_bad_arguments_are_refused_in_one_line(argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert says in err and err.count("\n") == 1 and "Traceback" not in err, err


def test_a_taken_port_is_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", "--data", str(tmp_path), "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert f"cannot listen on 127.0.0.1:{port}" in err and err.count("\n") == 1
    assert not (tmp_path / "store").exists()  # refused before the world was opened


def test_no_java_says_install_java_17(tmp_path: Path) -> None:
    bare = tmp_path / "bin"
    bare.mkdir()
    env = dict(os.environ, PATH=str(bare), XDG_CACHE_HOME=str(tmp_path / "cache"))
    run = subprocess.run([*CLI, "demo", "--no-rrd", "--data", str(tmp_path / "data")], env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert "Java 17" in run.stderr and run.stderr.count("\n") == 1 and "Traceback" not in run.stderr, run.stderr


def test_serve_prints_where_it_listens_and_warns_without_a_viewer(tmp_path: Path) -> None:
    port, no_viewer = free_port(), free_port()
    env = {k: v for k, v in os.environ.items() if k != "SEMANTIC_TWIN_TOKEN"}
    proc = subprocess.Popen([*CLI, "serve", "--data", str(tmp_path / "data"), "--port", str(port),
                             "--rerun", f"rerun+http://127.0.0.1:{no_viewer}/proxy"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        for line in proc.stdout:  # type: ignore[union-attr]
            lines.append(line)
            if line.startswith(f"semantic-twin serve: http://127.0.0.1:{port} "):
                break
        assert proc.poll() is None, "".join(lines)
        text = "".join(lines)
        assert f"no Rerun viewer answers at rerun+http://127.0.0.1:{no_viewer}/proxy" in text
        assert f"http://127.0.0.1:{port}/docs" in text and "paper_lab" in text
    finally:
        stop(proc, timeout=20)


def test_the_console_script_is_the_app_cli() -> None:
    script = shutil.which("semantic-twin", path=str(Path(sys.executable).parent))
    if script is None:
        pytest.skip("the package is not installed with its console script")
    out = subprocess.run([script, "--version"], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == f"semantic-twin {semantic_twin.__version__}"
