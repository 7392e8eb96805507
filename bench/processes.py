"""Servers a bench starts: wait until one answers on 127.0.0.1."""

from __future__ import annotations

import http.client
import subprocess
import time


def wait_up(port: int, path: str, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    """Return once GET `path` on 127.0.0.1:`port` answers below 500; RuntimeError if `proc` exits or time runs out."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server on port {port} exited with {proc.returncode}")
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
            c.request("GET", path)
            if c.getresponse().status < 500:
                return
        except OSError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"server on port {port} did not come up")
