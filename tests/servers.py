"""Helpers for tests that start real servers on 127.0.0.1."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def oxigraph_binary() -> str:
    """The `oxigraph` server installed beside this Python (skips the test if there is none)."""
    exe = Path(sys.executable).parent / "oxigraph"
    found = str(exe) if exe.exists() else shutil.which("oxigraph")
    if not found:
        pytest.skip("oxigraph server not installed")
    return found


def wait_until(answers: Callable[[], bool], proc: subprocess.Popen | None, what: str, timeout: float = 30.0) -> None:
    """Return once `answers()` is true; RuntimeError (with the output, if piped) if `proc` exits or time runs out."""
    deadline = time.monotonic() + timeout
    while not answers():
        if proc is not None and proc.poll() is not None:
            out = proc.stdout.read() if proc.stdout is not None else ""
            raise RuntimeError(f"{what} exited with {proc.returncode} before it answered: {out}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what} did not come up in {timeout:g} s")
        time.sleep(0.05)


def wait_http(url: str, proc: subprocess.Popen | None = None, timeout: float = 30.0) -> None:
    """Wait until `url` answers over HTTP, any status (RuntimeError if the process died, or `timeout` passed)."""
    def answers() -> bool:
        try:
            httpx.get(url, timeout=1.0)
            return True
        except httpx.HTTPError:
            return False
    wait_until(answers, proc, url, timeout)


def listening(port: int) -> bool:
    """True if something accepts TCP connections on 127.0.0.1:`port`."""
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        return True
    except OSError:
        return False


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """Terminate a process the test started and reap it; kill it if it outlives `timeout`."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def start_oxigraph(location: Path, extra: list[str] | None = None) -> tuple[subprocess.Popen, str]:
    """A real `oxigraph serve` on a free loopback port over `location`; (process, base URL) once it answers."""
    port = free_port()
    proc = subprocess.Popen([oxigraph_binary(), "serve", "--location", str(location), "--bind",
                             f"127.0.0.1:{port}", *(extra or [])],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_http(url + "/query?query=ASK%7B%7D", proc)
    except RuntimeError:
        stop(proc)  # one that never answered is not left running
        raise
    return proc, url


VIRTUOSO_INI = """[Database]
DatabaseFile = {d}/virtuoso.db
ErrorLogFile = {d}/virtuoso.log
LockFile = {d}/virtuoso.lck
TransactionFile = {d}/virtuoso.trx
xa_persistent_file = {d}/virtuoso.pxa
Striping = 0
TempStorage = TempDatabase

[TempDatabase]
DatabaseFile = {d}/virtuoso-temp.db
TransactionFile = {d}/virtuoso-temp.trx
Striping = 0

[Parameters]
ServerPort = 127.0.0.1:{sql_port}
NumberOfBuffers = 10000
MaxDirtyBuffers = 6000
DirsAllowed = ., {d}

[HTTPServer]
ServerPort = 127.0.0.1:{http_port}
ServerRoot = {d}
ServerThreads = 10

[SPARQL]
ResultSetMaxRows = 1000000
MaxQueryExecutionTime = 60
"""


def start_virtuoso(location: Path) -> tuple[subprocess.Popen, str]:
    """A real Virtuoso 7 (Debian's virtuoso-opensource-7-bin), both ports on 127.0.0.1, SPARQL updates granted.

    Skips the test, saying why, if Virtuoso is not installed.
    """
    exe, isql = shutil.which("virtuoso-t"), shutil.which("isql-vt")
    if not exe or not isql:
        pytest.skip("Virtuoso not installed (apt-get install virtuoso-opensource-7-bin)")
    sql_port, http_port = free_port(), free_port()
    ini = location / "virtuoso.ini"
    ini.write_text(VIRTUOSO_INI.format(d=location, sql_port=sql_port, http_port=http_port))
    proc = subprocess.Popen([exe, "-f", "-c", str(ini)], cwd=location,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{http_port}"
    wait_http(url + "/sparql?query=ASK%7B%7D", proc, timeout=60)
    subprocess.run([isql, f"127.0.0.1:{sql_port}", "dba", "dba", 'exec=GRANT SPARQL_UPDATE TO "SPARQL";'],
                   check=True, capture_output=True, timeout=30)
    return proc, url
