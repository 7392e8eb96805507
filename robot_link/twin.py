"""The twin as the robot link sees it, with the standard library: the robot's state streamed over one
WebSocket (`StateStream`), commands claimed and reported over one keep-alive HTTP connection; a dropped
connection is reopened on the next call."""

from __future__ import annotations

import http.client
import json
import logging
import threading
import time
import urllib.parse
from typing import Any, Callable

from .ws import WebSocket, WebSocketClosed

log = logging.getLogger("robot_link.twin")


class TwinUnavailable(ConnectionError):
    """The twin did not answer (down, restarting, or the network path is gone)."""


class TwinRefused(RuntimeError):
    """The twin answered with an error status (bad token, unknown home, invalid state)."""

    def __init__(self, status: int, body: str) -> None:
        super().__init__(f"HTTP {status}: {body[:300]}")
        self.status = status


class TwinLink:
    """HTTP to one robot of one home in the twin: `base/homes/{home}/robots/{robot}/…` with a bearer token."""

    def __init__(self, url: str, token: str | None, home: str, robot: str, *, timeout_s: float = 5.0) -> None:
        self._args = (url, token, home, robot, timeout_s)
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "http" or not parts.hostname:
            raise ValueError(f"twin URL must be http://host:port, not {url!r}")
        self.host, self.port = parts.hostname, parts.port or 80
        self.prefix = parts.path.rstrip("/") + f"/homes/{urllib.parse.quote(home)}/robots/{urllib.parse.quote(robot)}"
        self.headers = {"Content-Type": "application/json", **({"Authorization": f"Bearer {token}"} if token else {})}
        self.timeout_s = timeout_s
        self._conn: http.client.HTTPConnection | None = None
        self._lock = threading.Lock()
        self.up: bool | None = None  # None until the first call

    def another(self) -> TwinLink:
        """A link of its own to the same robot (one connection each: a long-polling claim must not hold up
        the state stream)."""
        url, token, home, robot, timeout_s = self._args
        return TwinLink(url, token, home, robot, timeout_s=timeout_s)

    def _request(self, method: str, path: str, body: Any = None, timeout_s: float | None = None) -> Any:
        data = json.dumps(body, separators=(",", ":")).encode() if body is not None else None
        with self._lock:
            for attempt in (0, 1):  # a keep-alive connection the server closed fails once: reopen it
                if self._conn is None:
                    self._conn = http.client.HTTPConnection(self.host, self.port, timeout=timeout_s or self.timeout_s)
                try:
                    self._conn.timeout = timeout_s or self.timeout_s
                    if self._conn.sock is not None:
                        self._conn.sock.settimeout(self._conn.timeout)
                    self._conn.request(method, self.prefix + path, body=data, headers=self.headers)
                    resp = self._conn.getresponse()
                    text = resp.read().decode("utf-8", "replace")
                    break
                except (OSError, http.client.HTTPException) as exc:
                    self._conn.close()
                    self._conn = None
                    if attempt:
                        self._mark(False, exc)
                        raise TwinUnavailable(f"twin at {self.host}:{self.port}: {exc}") from exc
        self._mark(True)
        if resp.status >= 400:
            raise TwinRefused(resp.status, text)
        return json.loads(text) if text else None

    def _mark(self, up: bool, why: Exception | None = None) -> None:
        if up != self.up:
            if up:
                log.warning("twin at %s:%s reachable%s", self.host, self.port, " again" if self.up is False else "")
            else:
                log.warning("twin at %s:%s unreachable (%s); retrying", self.host, self.port, why)
            self.up = up

    def put_state(self, state: dict[str, Any]) -> None:
        """PUT the robot's state (the live-twin contract)."""
        self._request("PUT", "/state", state)

    def stream(self, window: int = 1) -> StateStream:
        """The robot's state WebSocket, with up to `window` frames in flight (see `StateStream`)."""
        return StateStream(self, window)

    def claim(self, wait_s: float = 0.5) -> dict[str, Any]:
        """`{"commands": [queued ones, now marked sent], "active": [ids of every sent, unfinished one]}`
        (waits up to wait_s for a command to arrive)."""
        out = self._request("POST", f"/commands/claim?wait_s={wait_s:g}", {}, timeout_s=wait_s + self.timeout_s)
        return {"commands": list(out.get("commands", [])), "active": list(out.get("active", []))}

    def report(self, cid: str, status: str, reason: str) -> None:
        """Tell the twin a command failed on the robot side (e.g. it could not be published)."""
        self._request("POST", f"/commands/{urllib.parse.quote(cid)}/report", {"status": status, "reason": reason})

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None


class StateStream:
    """The robot's state over one WebSocket (`…/state/ws`): each frame a state or a batch of them, each answered.

    Up to `window` frames are in flight before a send waits for the oldest answer (1: each send waits
    for its own). A refusal raises TwinRefused; a lost connection raises TwinUnavailable, and the next
    send opens a new one."""

    def __init__(self, link: TwinLink, window: int = 1) -> None:
        self.link, self.window = link, window
        self._ws: WebSocket | None = None
        self._unanswered = 0

    def send(self, states: list[dict[str, Any]]) -> None:
        """Send states in one frame (a list of one is sent as the message itself)."""
        self._exchange(json.dumps(states[0] if len(states) == 1 else states, separators=(",", ":")), self.window)

    def send_one(self, state: dict[str, Any]) -> None:
        """Send one state."""
        self.send([state])

    def flush(self) -> None:
        """Wait for the answer to every frame sent."""
        self._exchange(None, 1)

    def _exchange(self, text: str | None, window: int) -> None:
        """Send a frame (if any), then read answers until fewer than `window` are outstanding."""
        link = self.link
        try:
            if self._ws is None:
                self._ws = WebSocket(link.host, link.port, link.prefix + "/state/ws", link.headers, link.timeout_s)
                self._unanswered = 0
            if text is not None:
                self._ws.send_text(text)
                self._unanswered += 1
            while self._unanswered >= window:
                self._unanswered -= 1
                answer = json.loads(self._ws.recv_text(link.timeout_s))
                if "error" in answer:  # a refused handshake ends the connection: always start a new one
                    self.close()
                    link._mark(True)
                    raise TwinRefused(int(answer.get("status", 422)), json.dumps(answer))
        except (OSError, WebSocketClosed, ValueError) as exc:
            self.close()
            link._mark(False, exc)
            raise TwinUnavailable(f"twin at {link.host}:{link.port}: {exc}") from exc
        link._mark(True)

    def close(self) -> None:
        if self._ws is not None:
            self._ws.close()
            self._ws = None


class StateDelta:
    """What changed in a full state since the last one sent: the twin takes partial messages, and a message
    with only the moving joints costs it about half (4.0 vs 7.5 ms median for TIAGo's full joint set)."""

    def __init__(self) -> None:
        self._joints: dict[str, float] = {}
        self._base: dict[str, float] | None = None

    def message(self, state: dict[str, Any]) -> dict[str, Any]:
        """The partial message for `state` (always its time)."""
        out: dict[str, Any] = {"time": state["time"]}
        joints = {k: v for k, v in state.get("joints", {}).items() if self._joints.get(k) != v}
        if joints:
            out["joints"] = joints
        if state.get("base") is not None and state["base"] != self._base:
            out["base"] = state["base"]
        return out

    def sent(self, state: dict[str, Any]) -> None:
        """`state` reached the twin."""
        self._joints.update(state.get("joints", {}))
        self._base = state.get("base", self._base)

    def reset(self) -> None:
        """The twin may have missed something (a failed send, a restart): send everything next time."""
        self._joints.clear()
        self._base = None


def partial(put: Callable[[dict[str, Any]], None]) -> Callable[[dict[str, Any]], None]:
    """A sender of full states that puts only what changed (everything again after a failure)."""
    delta = StateDelta()

    def send(state: dict[str, Any]) -> None:
        try:
            put(delta.message(state))
        except Exception:
            delta.reset()
            raise
        delta.sent(state)
    return send


class StateSender:
    """Sends the latest state on its own thread as soon as the previous send is done (newer states replace
    older unsent ones), so a slow twin delays the stream but never lets it fall behind."""

    def __init__(self, send: Callable[[dict[str, Any]], None], retry_s: float = 0.5) -> None:
        self._send, self.retry_s = send, retry_s
        self._pending: dict[str, Any] | None = None
        self._cv = threading.Condition()
        self._stop = False
        self.sent = 0
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name="state-sender", daemon=True)
        self._thread.start()

    def offer(self, state: dict[str, Any]) -> None:
        """Queue a state (replacing an unsent one)."""
        with self._cv:
            if self._pending is not None:
                self.dropped += 1
            self._pending = state
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._pending is None and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                state, self._pending = self._pending, None
            if state is None:
                continue
            try:
                self._send(state)
                self.sent += 1
            except TwinUnavailable:
                time.sleep(self.retry_s)
            except TwinRefused as exc:
                log.error("twin refused the state: %s", exc)
                time.sleep(self.retry_s)

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=2.0)
