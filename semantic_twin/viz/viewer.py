"""Opening a recording: native viewer or web viewer, always bound to 127.0.0.1."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any


def rerun_binary() -> str:
    """The Rerun CLI binary shipped with the SDK (the `rerun` on PATH is a Python wrapper of it)."""
    import rerun_cli

    return str(Path(rerun_cli.__file__).parent / "rerun")


def spawn_viewer(rrd: Path | str, *, port: int = 9877) -> subprocess.Popen:
    """Open the recording in a native viewer window (its gRPC server on 127.0.0.1:port); does not wait."""
    return subprocess.Popen([rerun_binary(), "--bind", "127.0.0.1", "--port", str(port), str(rrd)])


def serve_web(rrd: Path | str, *, port: int = 9876, web_port: int = 9090, wait: bool = True) -> subprocess.Popen:
    """Serve the recording to the web viewer on 127.0.0.1 (http://127.0.0.1:web_port); blocks until Ctrl-C if wait."""
    proc = subprocess.Popen([rerun_binary(), "--serve-web", "--bind", "127.0.0.1", "--port", str(port),
                             "--web-viewer-port", str(web_port), str(rrd)])
    print(f"Rerun web viewer: http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port}%2Fproxy "
          "(Ctrl-C to stop)")
    if wait:
        try:
            proc.wait()
        except KeyboardInterrupt:
            proc.terminate()
            proc.wait(timeout=10)
    return proc


def start_headless_viewer(port: int, *, extra_args: tuple[str, ...] = (), attempts: int = 100,
                          delay_s: float = 0.1) -> tuple[subprocess.Popen, Any]:
    """A headless native viewer on 127.0.0.1:port and a connected `ViewerClient`; the client is None if it never answered."""
    import os
    import time

    from rerun.experimental import ViewerClient

    env = dict(os.environ, RERUN_ANALYTICS="0")
    proc = subprocess.Popen([rerun_binary(), "--headless", "--bind", "127.0.0.1", "--port", str(port), *extra_args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    for _ in range(attempts):
        if proc.poll() is not None:
            break
        try:
            client = ViewerClient(url)
            client.get_state()
            return proc, client
        except Exception:  # the viewer is still starting: its gRPC server refuses connections
            time.sleep(delay_s)
    return proc, None


def viewer_address(url: str) -> tuple[str | None, int]:
    """Host and port of a `rerun+http(s)://host:port/proxy` URL (port 9876 when absent)."""
    from urllib.parse import urlparse

    parsed = urlparse(url.replace("rerun+http", "http", 1))
    return parsed.hostname, parsed.port or 9876


def viewer_listening(url: str, timeout_s: float = 0.5) -> bool:
    """Whether something accepts TCP connections where the Rerun URL points."""
    import socket

    host, port = viewer_address(url)
    try:
        socket.create_connection((host or "127.0.0.1", port), timeout=timeout_s).close()
        return True
    except OSError:
        return False
