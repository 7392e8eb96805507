"""The outbound side of an allowed SERVICE or LOAD: a relay on 127.0.0.1 with a connect and a read timeout.

pyoxigraph's HTTP client has no timeout of its own: an endpoint that accepts and never answers
holds the query until its deadline (and an update's LOAD for ever). So the allowed endpoint IRIs
of a query or update are rewritten to this relay, which forwards the call with httpx under the
timeouts and answers 504 when one passes; the engine then fails the query with that 504, which
the runners report as `SERVICE_TIMEOUT`. The relay forwards only to allowed endpoints and never
follows a redirect, so it is no way around `--sparql-service-allow`.
"""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import quote, unquote

import httpx

from semantic_twin.sparql_guard import QueryLimits
from semantic_twin.sparql_text import with_endpoints

SERVICE_TIMEOUT = ("a SERVICE or LOAD endpoint did not answer within its connect or read timeout "
                   "(--sparql-service-connect-timeout, --sparql-service-read-timeout)")
_FORWARDED = ("accept", "content-type", "user-agent")
MAX_ANSWER_BYTES = 64 << 20  # an allowed endpoint's answer, read whole before it is passed on


def is_relay_timeout(exc: BaseException) -> bool:
    """Whether the engine's error is the relay's 504 (an endpoint that passed a timeout)."""
    return "504 Gateway Timeout" in str(exc)


class ServiceRelay:
    """A threaded HTTP relay to the allowed endpoints of `limits`, and the rewriting of texts to go through it."""

    def __init__(self, limits: QueryLimits) -> None:
        self.limits = limits
        timeout = httpx.Timeout(limits.service_read_timeout_s, connect=limits.service_connect_timeout_s)
        relay = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                relay._forward(self, timeout)

            def do_POST(self) -> None:
                relay._forward(self, timeout)

            def log_message(self, *args: object) -> None:
                pass

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self._server.server_port}/"
        self._thread = threading.Thread(target=self._server.serve_forever, name="service-relay", daemon=True)
        self._thread.start()

    def route(self, sparql: str) -> str:
        """`sparql` with the endpoint IRI of each SERVICE and LOAD replaced by this relay's address for it."""
        return with_endpoints(sparql, lambda iri: self.url + quote(iri, safe=""))[0]

    def _forward(self, req: BaseHTTPRequestHandler, timeout: httpx.Timeout) -> None:
        target = unquote(req.path[1:])
        if not self.limits.allows(target):
            self._reply(req, 403, b"not an allowed endpoint")
            return
        body = req.rfile.read(int(req.headers.get("content-length") or 0))
        headers = {k: v for k in _FORWARDED if (v := req.headers.get(k)) is not None}
        try:
            # The answer is read whole and sent with its length: the engine's HTTP client takes a body
            # without one as empty (an allowed LOAD then loaded nothing, and a SERVICE matched nothing).
            with httpx.Client(timeout=timeout, follow_redirects=False) as client, \
                    client.stream(req.command, target, content=body or None, headers=headers) as r:
                chunks, size = [], 0
                for chunk in r.iter_bytes():
                    size += len(chunk)
                    if size > MAX_ANSWER_BYTES:
                        self._reply(req, 502, b"the endpoint's answer is larger than the relay takes")
                        return
                    chunks.append(chunk)
                status, ctype = r.status_code, r.headers.get("content-type", "application/octet-stream")
        except httpx.TimeoutException:
            self._reply(req, 504, b"the endpoint did not answer in time")
            return
        except httpx.HTTPError:
            self._reply(req, 502, b"the endpoint could not be reached")
            return
        try:
            data = b"".join(chunks)
            req.send_response(status)
            req.send_header("content-type", ctype)
            req.send_header("content-length", str(len(data)))
            req.end_headers()
            req.wfile.write(data)
        except OSError:
            pass  # the engine hung up (its query was stopped)

    @staticmethod
    def _reply(req: BaseHTTPRequestHandler, status: int, text: bytes) -> None:
        try:
            req.send_response(status)
            req.send_header("content-type", "text/plain")
            req.send_header("content-length", str(len(text)))
            req.end_headers()
            req.wfile.write(text)
        except OSError:
            pass  # the engine hung up

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()


__all__ = ["SERVICE_TIMEOUT", "ServiceRelay", "is_relay_timeout"]
