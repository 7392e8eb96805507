"""`semantic-twin serve` on the embedded store: paper lab loaded once, data kept across restarts, token handling."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import httpx

from api.server import run
from api_fixtures import TOKEN, free_port, stop, wait_http

ROOT = Path(__file__).resolve().parents[1]
CUP = {"id": "kept_cup", "class": "Cup", "pose": {"x": 3.0, "y": -3.3, "z": 0.75}, "size": {"x": 0.08, "y": 0.08, "z": 0.1}}


def serve(data: Path, *extra: str, token: str | None = None) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k != "SEMANTIC_TWIN_TOKEN"}
    if token:
        env["SEMANTIC_TWIN_TOKEN"] = token
    proc = subprocess.Popen([sys.executable, "-m", "semantic_twin.app.cli", "serve", "--data", str(data), "--port",
                             str(port), *extra], cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    wait_http(url + "/health", proc, timeout=120)
    return proc, url


def test_embedded_serve_keeps_data(tmp_path: Path) -> None:
    data = tmp_path / "data"
    proc, url = serve(data, token=TOKEN)
    try:
        assert httpx.get(url + "/homes").json()["homes"] == ["paper_lab"]
        r = httpx.post(url + "/objects", json=CUP, headers={"Authorization": f"Bearer {TOKEN}"})
        assert r.status_code == 201, r.text
    finally:
        stop(proc)
    # restarted without a token: the data is there, and writes are refused
    proc, url = serve(data)
    try:
        assert httpx.get(url + "/objects/kept_cup").json()["relations"]["onTopOf"] == "table2"
        r = httpx.delete(url + "/objects/kept_cup", headers={"Authorization": f"Bearer {TOKEN}"})
        assert r.status_code == 403 and "token" in r.json()["detail"]
    finally:
        stop(proc)
    # --token on the command line, --auth-reads
    proc, url = serve(data, "--token", "cli-token", "--auth-reads")
    try:
        assert httpx.get(url + "/objects/kept_cup").status_code == 401
        assert httpx.get(url + "/objects/kept_cup", headers={"Authorization": "Bearer cli-token"}).status_code == 200
    finally:
        stop(proc)


def test_auth_reads_needs_a_token(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("SEMANTIC_TWIN_TOKEN", raising=False)
    args = argparse.Namespace(data=tmp_path, store=None, host="127.0.0.1", port=free_port(), token=None,
                              auth_reads=True, query_timeout=10.0)
    assert run(args) == 2
