"""A query worker process: opens the embedded store read-only and answers SPARQL jobs sent over a pipe.

Its own process, so the server can kill it when a query passes its deadline (an aggregate or a
query plan that runs for minutes cannot be interrupted inside pyoxigraph), and so its memory goes
back to the system with it. Home-scoped queries are answered from its in-memory copy of the home
once it has one (see worker_copies).
"""

from __future__ import annotations

import os
import pickle
import socket
import struct
import sys
import time
from typing import Any

import pyoxigraph as ox

from semantic_twin.store import default_graph_is_union

from .service_relay import SERVICE_TIMEOUT, is_relay_timeout
from .sparql_protocol import GRAPH_TYPES, RESULT_TYPES, NotAcceptable, negotiate
from .worker_copies import WorkerCopies


HEADER = struct.Struct("!Q")  # each message on the pipe: its length, then its pickle


def frame(message: Any) -> bytes:
    """One message as it goes on the pipe."""
    body = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return HEADER.pack(len(body)) + body


def _read(sock: socket.socket, n: int) -> bytes | None:
    """Exactly n bytes, or None once the other end has closed."""
    buf = bytearray(n)
    view, got = memoryview(buf), 0
    while got < n:
        k = sock.recv_into(view[got:])
        if k == 0:
            return None
        got += k
    return bytes(buf)


def receive(sock: socket.socket) -> Any:
    """The next message, or None once the server has closed the pipe."""
    header = _read(sock, HEADER.size)
    body = None if header is None else _read(sock, HEADER.unpack(header)[0])
    return None if body is None else pickle.loads(body)


class _TooLarge(Exception):
    pass


class _Sink:
    """A binary sink for pyoxigraph's serialisers, refusing more than `limit` bytes."""

    def __init__(self, limit: int) -> None:
        self.limit, self.size, self.parts = limit, 0, []  # type: ignore[var-annotated]

    def write(self, b: bytes) -> int:
        self.size += len(b)
        if self.size > self.limit:
            raise _TooLarge()
        self.parts.append(bytes(b))
        return len(b)

    def flush(self) -> None:
        pass


def rss_bytes() -> int:
    """This process's resident memory now.

    Not getrusage's peak: Linux keeps that across execve, so a worker started by a large process (a
    test run at 3 GB) reported its parent's peak and was replaced after every query.
    """
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def answer(store: ox.Store, job: dict[str, Any], copies: WorkerCopies) -> tuple[str, Any, Any, str]:
    """("ok", body, media, source) or ("error", kind, message, source) for one job; never raises for a bad
    query. `source` is what answered: "copy" (this worker's copy of the job's home) or "store"."""
    graphs = job["default_graph"]
    spec = job.get("copy")
    sink = _Sink(job["max_result_bytes"])
    source = "store"
    try:
        copy = copies.usable(store, spec) if spec is not None else None
        if copy is not None:
            source = "copy"
            result = copy.store.query(job["sparql"])
        else:
            result = store.query(job["sparql"],
                                 default_graph=None if graphs is None else [ox.NamedNode(g) for g in graphs],
                                 named_graphs=None if job["named_graphs"] is None
                                 else [ox.NamedNode(g) for g in job["named_graphs"]],
                                 use_default_graph_as_union=default_graph_is_union(
                                     job["sparql"], True, graphs, job["named_graphs"]))
        offers = RESULT_TYPES if isinstance(result, (ox.QuerySolutions, ox.QueryBoolean)) else GRAPH_TYPES
        media, fmt = negotiate(job["accept"], offers)
        result.serialize(sink, format=fmt)
        return "ok", b"".join(sink.parts), media, source
    except NotAcceptable as exc:
        return "error", "not_acceptable", str(exc), source
    except SyntaxError as exc:
        return "error", "syntax", f"malformed SPARQL query: {exc}", source
    except _TooLarge:
        return "error", "too_large", f"the result is larger than {job['max_result_bytes']} bytes", source
    except (OSError, RuntimeError) as exc:
        if sink.size > sink.limit:
            return "error", "too_large", f"the result is larger than {job['max_result_bytes']} bytes", source
        if is_relay_timeout(exc):
            return "error", "service_timeout", SERVICE_TIMEOUT, source
        # Not echoed: the message of a failed SERVICE call can carry what the endpoint sent.
        return "error", "evaluation", f"query evaluation failed ({type(exc).__name__})", source


def main(sock: socket.socket, path: str) -> None:
    """Serve jobs until the pipe closes; reopen the store whenever the writer's generation key changed."""
    store, generation = None, None
    copies = WorkerCopies()
    while True:
        job = receive(sock)
        if job is None:
            return
        if store is None or job["generation"] != generation:
            store = None  # the old snapshot's files are released before the new one opens
            try:
                store = ox.Store.read_only(path)
            except OSError as exc:
                sock.sendall(frame(("error", "store", f"cannot open the store read-only: {exc}", rss_bytes(),
                                    {"source": "store", "eval_ms": 0.0, "copy_revision": None})))
                continue
            generation = job["generation"]
        t0 = time.perf_counter()
        status, a, b, source = answer(store, job, copies)
        spec = job.get("copy")
        # The reply's meta: what answered, how long it took (evaluation and serialisation), and the
        # revision of this worker's copy of the job's home (None without one).
        meta = {"source": source, "eval_ms": 1e3 * (time.perf_counter() - t0),
                "copy_revision": copies.revision(spec["home"]) if spec is not None else None}
        sock.sendall(frame((status, a, b, rss_bytes(), meta)))


if __name__ == "__main__":  # python -m api.query_worker STORE_PATH FD (started by api.query_runner)
    main(socket.socket(fileno=int(sys.argv[2])), sys.argv[1])


__all__ = ["HEADER", "answer", "frame", "main", "receive", "rss_bytes"]
