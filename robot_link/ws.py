"""A WebSocket client with the standard library (RFC 6455: the handshake, masked text frames out, frames in),
for the ROS 1 nodes, which run under Debian's Python without the venv's packages."""

from __future__ import annotations

import base64
import hashlib
import os
import socket
import struct

GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
TEXT, CLOSE, PING, PONG = 0x1, 0x8, 0x9, 0xA


class WebSocketClosed(ConnectionError):
    """The server closed the WebSocket (its close frame, or the connection ended)."""


def _masked(payload: bytes, mask: bytes) -> bytes:
    n = len(payload)
    key = int.from_bytes((mask * (n // 4 + 1))[:n], "big")  # one big-integer XOR instead of a loop per byte
    return (int.from_bytes(payload, "big") ^ key).to_bytes(n, "big")


class WebSocket:
    """One client connection: `send_text`, `recv_text` (pings answered, a close frame raises WebSocketClosed)."""

    def __init__(self, host: str, port: int, path: str, headers: dict[str, str], timeout_s: float) -> None:
        self._sock = socket.create_connection((host, port), timeout=timeout_s)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._buf = b""
        key = base64.b64encode(os.urandom(16)).decode()
        lines = [f"GET {path} HTTP/1.1", f"Host: {host}:{port}", "Upgrade: websocket", "Connection: Upgrade",
                 f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13",
                 *(f"{k}: {v}" for k, v in headers.items() if k.lower() != "content-type")]
        try:
            self._sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
            head = self._read_until(b"\r\n\r\n").decode("latin-1")
        except BaseException:
            self._sock.close()
            raise
        status, *fields = head.split("\r\n")
        answer = {k.strip().lower(): v.strip() for k, _, v in (f.partition(":") for f in fields)}
        accept = base64.b64encode(hashlib.sha1((key + GUID).encode()).digest()).decode()
        if status.split(" ")[1:2] != ["101"] or answer.get("sec-websocket-accept") != accept:
            self._sock.close()
            raise WebSocketClosed(f"the server refused the WebSocket: {status}")

    def _read_until(self, end: bytes) -> bytes:
        while end not in self._buf:
            self._fill()
        head, self._buf = self._buf.split(end, 1)
        return head

    def _fill(self) -> None:
        chunk = self._sock.recv(65536)
        if not chunk:
            raise WebSocketClosed("the connection ended")
        self._buf += chunk

    def _frame(self) -> tuple[int, bytes]:
        """The next whole frame (first byte, payload); nothing is consumed until all of it arrived."""
        while True:
            buf = self._buf
            if len(buf) >= 2:
                n, at = buf[1] & 0x7F, 2
                if n >= 126:
                    at = 4 if n == 126 else 10
                    n = int.from_bytes(buf[2:at], "big") if len(buf) >= at else -1
                if n >= 0 and len(buf) >= at + n:  # a server's frames are not masked
                    self._buf = buf[at + n:]
                    return buf[0], buf[at:at + n]
            self._fill()

    def _send(self, opcode: int, payload: bytes) -> None:
        n = len(payload)
        size = struct.pack("!B", 0x80 | n) if n < 126 else (
            struct.pack("!BH", 0x80 | 126, n) if n < 1 << 16 else struct.pack("!BQ", 0x80 | 127, n))
        mask = os.urandom(4)
        self._sock.sendall(bytes([0x80 | opcode]) + size + mask + _masked(payload, mask))

    def send_text(self, text: str) -> None:
        """Send one text frame."""
        self._send(TEXT, text.encode())

    def recv_text(self, timeout_s: float | None) -> str:
        """The next text message (socket.timeout if none came within `timeout_s`)."""
        self._sock.settimeout(timeout_s)
        parts: list[bytes] = []
        while True:
            b0, payload = self._frame()
            opcode = b0 & 0x0F
            if opcode == PING:
                self._send(PONG, payload)
            elif opcode == CLOSE:
                raise WebSocketClosed(f"the server closed the WebSocket: {payload[2:].decode('utf-8', 'replace')}")
            elif opcode != PONG:
                parts.append(payload)
                if b0 & 0x80:  # the final fragment
                    return b"".join(parts).decode()

    def close(self) -> None:
        try:
            self._send(CLOSE, struct.pack("!H", 1000))
        except OSError:
            pass
        self._sock.close()
