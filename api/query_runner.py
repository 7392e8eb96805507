"""Where SPARQL queries are evaluated under their time limit: worker processes, or worker threads.

Processes (the embedded store on disk, what `serve` runs): a small pool of worker processes
(`api.query_worker`) opens the store read-only. A query whose answer has not come back at its
deadline gets 503, and its worker is killed and replaced, so no number of runaway queries
(aggregates over cross joins, query plans that run for minutes, a SERVICE that never answers)
holds the endpoint past one deadline, and their memory goes with the worker. A worker that
grows past `max_worker_rss` is replaced too. See docs/ARCHITECTURE.md for the measurement.

Threads (the in-memory store and the remote store): a query is evaluated on a daemon thread, and
its result is serialised into a writer whose `write()` raises once the deadline has passed, so a
query that streams rows stops within milliseconds of its deadline. One that produces no row
before it has done all its work cannot be interrupted from Python: the client gets its 503 at the
deadline, the evaluation finishes in the background and is discarded. At most `max_abandoned`
such abandoned evaluations may run at once; past that, new queries get 503 at once. (On the
remote store the deadline is the HTTP call's timeout, so nothing runs on here.)
"""

from __future__ import annotations

import asyncio
import pickle
import queue
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import pyoxigraph as ox

from semantic_twin.errors import InvalidQueryError, QueryTimeoutError, StoreError, TwinError
from semantic_twin.world import World

from .query_worker import HEADER, frame
from .service_relay import SERVICE_TIMEOUT, is_relay_timeout
from .sparql_protocol import GRAPH_TYPES, RESULT_TYPES, NotAcceptable, negotiate

MAX_RESULT_BYTES = 256 << 20
MAX_WORKER_RSS = 512 << 20
_SHUTTING_DOWN = "the server is shutting down; retry when it is back"


@dataclass(frozen=True)
class QueryJob:
    """A query ready for the store: full text (prefixes added), dataset, and the Accept header.

    `home` (with its `revision`) is set when a copy of that home may answer instead: the default
    graph is the home plus the ontology and the query names no dataset and no GRAPH.
    """

    sparql: str
    default_graph: list[str] | None
    named_graphs: list[str] | None
    accept: str | None
    home: str | None = None
    revision: str | None = None


class QueryAnswer(NamedTuple):
    """A serialised result, its media type, what answered it ("copy" or "store") and how long that took."""

    body: bytes
    media: str
    source: str
    eval_ms: float


class QueryRunner(Protocol):
    timeout_s: float

    async def run(self, job: QueryJob) -> QueryAnswer: ...

    def close(self) -> None: ...


# --- threads -----------------------------------------------------------------------------------
class _Deadline(Exception):
    pass


class _DeadlineWriter:
    """A binary sink for pyoxigraph's serialisers that aborts them once the deadline has passed."""

    def __init__(self, deadline: float, cancelled: threading.Event, limit: int) -> None:
        self.deadline, self.cancelled, self.limit = deadline, cancelled, limit
        self.parts: list[bytes] = []
        self.size = 0

    def write(self, b: bytes) -> int:
        if self.cancelled.is_set() or time.monotonic() > self.deadline:
            raise _Deadline("deadline")
        self.size += len(b)
        if self.size > self.limit:
            raise _Deadline("size")
        self.parts.append(bytes(b))
        return len(b)

    def flush(self) -> None:
        pass


class DaemonPool:
    """A fixed pool of daemon threads (an abandoned evaluation must not hold up interpreter exit)."""

    def __init__(self, n: int) -> None:
        self._q: queue.SimpleQueue[tuple[Future, Callable[..., Any], dict[str, Any]] | None] = queue.SimpleQueue()
        self._threads = [threading.Thread(target=self._work, name=f"sparql-{i}", daemon=True) for i in range(n)]
        for t in self._threads:
            t.start()

    def _work(self) -> None:
        while (job := self._q.get()) is not None:
            fut, fn, kwargs = job
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(**kwargs))
            except BaseException as exc:  # noqa: BLE001 - handed to the waiting request
                fut.set_exception(exc)

    def submit(self, fn: Callable[..., Any], **kwargs: Any) -> Future:
        fut: Future = Future()
        self._q.put((fut, fn, kwargs))
        return fut

    def shutdown(self) -> None:
        for _ in self._threads:
            self._q.put(None)


class ThreadRunner:
    """Evaluates queries on daemon threads under a time limit (see the module doc)."""

    def __init__(self, world: World, *, timeout_s: float = 10.0, max_abandoned: int = 2, workers: int = 16,
                 max_result_bytes: int = MAX_RESULT_BYTES) -> None:
        self.world, self.timeout_s, self.max_abandoned = world, timeout_s, max_abandoned
        self.max_result_bytes = max_result_bytes
        self._pool = DaemonPool(workers + max_abandoned)
        self._abandoned = 0
        self._lock = threading.Lock()

    @property
    def abandoned(self) -> int:
        """Evaluations that passed their deadline and are still running."""
        return self._abandoned

    def evaluate(self, job: QueryJob, deadline: float, cancelled: threading.Event) -> QueryAnswer:
        """Run one query and serialise its result in the negotiated format (runs on a worker thread)."""
        t0 = time.perf_counter()
        # RemoteStore: the HTTP call gets the deadline (the embedded store cannot interrupt a query)
        with self.world.store.time_limit(deadline - time.monotonic()):
            try:
                result = self.world.store.query(job.sparql, default_graph=job.default_graph,
                                                named_graphs=job.named_graphs,
                                                union_default_graph=job.default_graph is None)
            except (OSError, RuntimeError) as exc:
                if is_relay_timeout(exc):
                    raise QueryTimeoutError(SERVICE_TIMEOUT) from None
                # Not echoed: the message of a failed SERVICE call can carry what the endpoint sent.
                raise InvalidQueryError(f"query evaluation failed ({type(exc).__name__})") from None
        try:
            media, fmt = negotiate(job.accept, RESULT_TYPES if isinstance(result, (ox.QuerySolutions, ox.QueryBoolean))
                                   else GRAPH_TYPES)
        except NotAcceptable:
            del result
            raise
        out = _DeadlineWriter(deadline, cancelled, self.max_result_bytes)
        error = self._serialize(result, out, fmt)
        # pyoxigraph's result iterators must be dropped on the thread that made them: drop it here,
        # before an error (whose traceback could keep it alive) leaves this thread.
        del result
        if error is not None:
            raise error
        return QueryAnswer(b"".join(out.parts), media, "store", 1e3 * (time.perf_counter() - t0))

    def _serialize(self, result: Any, out: _DeadlineWriter, fmt: Any) -> TwinError | None:
        """Serialise into `out`; return (not raise) the error, so no traceback holds on to `result`."""
        try:
            if isinstance(result, (ox.QuerySolutions, ox.QueryTriples, ox.QueryBoolean)):
                result.serialize(out, format=fmt)
            else:  # a list of triples from the remote store
                ox.serialize(result, out, format=fmt)
            return None
        except _Deadline as exc:
            reason = str(exc)
        except (OSError, RuntimeError) as exc:
            if is_relay_timeout(exc):
                return QueryTimeoutError(SERVICE_TIMEOUT)
            reason = "deadline" if "deadline" in str(exc) else "size" if "size" in str(exc) else type(exc).__name__
        if reason == "size":
            return QueryTimeoutError(f"the result is larger than {self.max_result_bytes} bytes; "
                                     "narrow the query or add a LIMIT")
        if reason == "deadline":
            return QueryTimeoutError(f"query exceeded the {self.timeout_s:g} s time limit and was cancelled")
        return InvalidQueryError(f"query evaluation failed ({reason})")

    async def run(self, job: QueryJob) -> QueryAnswer:
        if self._abandoned >= self.max_abandoned:
            raise QueryTimeoutError(f"the server is still finishing {self._abandoned} cancelled queries; retry later")
        deadline = time.monotonic() + self.timeout_s
        cancelled = threading.Event()
        fut = self._pool.submit(self.evaluate, job=job, deadline=deadline, cancelled=cancelled)
        afut = asyncio.wrap_future(fut)
        try:
            return await asyncio.wait_for(asyncio.shield(afut), timeout=self.timeout_s + 0.05)
        except asyncio.TimeoutError:
            cancelled.set()
            afut.add_done_callback(lambda f: f.cancelled() or f.exception())  # retrieved: no "never retrieved" log
            with self._lock:
                self._abandoned += 1

            def done(_: Any) -> None:
                with self._lock:
                    self._abandoned -= 1

            fut.add_done_callback(done)
            raise QueryTimeoutError(f"query exceeded the {self.timeout_s:g} s time limit; its evaluation "
                                    "is being abandoned") from None

    def close(self) -> None:
        self._pool.shutdown()


# --- processes ---------------------------------------------------------------------------------
class _Worker:
    """One worker process (`python -m api.query_worker`) and the parent's end of its socket pair.

    Started as a plain subprocess rather than by multiprocessing's spawn, which would re-import the
    server's main module in the worker (and run it, if it is a script without a main guard).
    """

    def __init__(self, path: str) -> None:
        parent, child = socket.socketpair()
        try:
            # -P: the working directory must not shadow the installed `api` package (bench/api.py would)
            self.proc = subprocess.Popen([sys.executable, "-P", "-m", "api.query_worker", path, str(child.fileno())],
                                         pass_fds=[child.fileno()], stdin=subprocess.DEVNULL)
        finally:
            child.close()
        parent.setblocking(False)  # driven by the event loop (loop.sock_*)
        self.sock = parent
        self.copies: dict[str, str | None] = {}  # home → the revision of this worker's copy, as it last said

    async def exchange(self, message: dict[str, Any]) -> Any:
        """Send one job and read its reply, on the running event loop (no thread in between)."""
        loop = asyncio.get_running_loop()
        await loop.sock_sendall(self.sock, frame(message))
        header = await self._read(loop, HEADER.size)
        return pickle.loads(await self._read(loop, HEADER.unpack(header)[0]))

    async def _read(self, loop: asyncio.AbstractEventLoop, n: int) -> bytearray:
        buf = bytearray(n)
        view, got = memoryview(buf), 0
        while got < n:
            k = await loop.sock_recv_into(self.sock, view[got:])
            if k == 0:
                raise EOFError("the query worker closed its pipe")
            got += k
        return buf

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait(5)
        self.sock.close()


_ERRORS: dict[str, Callable[[str], Exception]] = {
    "syntax": InvalidQueryError, "evaluation": InvalidQueryError, "not_acceptable": NotAcceptable,
    "too_large": lambda m: QueryTimeoutError(m + "; narrow the query or add a LIMIT"), "store": StoreError,
    "service_timeout": QueryTimeoutError,
}


class ProcessRunner:
    """Evaluates queries in a pool of worker processes over the store opened read-only (see the module doc).

    The event loop talks to the workers' sockets itself: a waiter thread per query cost a GIL hand-off
    each way (small queries with 8 in flight: 0.77-0.98x the thread runner's rate with waiter threads,
    1.11-1.17x without; bench/query_isolation.py, docs/BENCHMARKS.md).
    """

    def __init__(self, world: World, store_path: Path, *, timeout_s: float = 10.0, workers: int = 2,
                 max_result_bytes: int = MAX_RESULT_BYTES, max_worker_rss: int = MAX_WORKER_RSS) -> None:
        self.world, self.timeout_s, self.path = world, timeout_s, str(store_path)
        self.workers, self.max_result_bytes, self.max_worker_rss = workers, max_result_bytes, max_worker_rss
        self._idle: deque[_Worker] = deque()
        # Queries waiting for a worker, each with the loop it waits on (tests run apps on several loops).
        self._waiting: deque[tuple[asyncio.AbstractEventLoop, asyncio.Future[_Worker]]] = deque()
        self._closed = False
        self._all: set[_Worker] = set()  # idle and busy: close() stops every one
        self._lock = threading.Lock()
        self.killed = 0
        for _ in range(workers):
            self._start()

    @property
    def worker_pids(self) -> list[int]:
        """The worker processes' pids, idle and busy (for watching their memory)."""
        with self._lock:
            return [w.proc.pid for w in self._all]

    def _start(self) -> None:
        with self._lock:
            if self._closed:
                return
            worker = _Worker(self.path)
            self._all.add(worker)
        self._release(worker)

    def _release(self, worker: _Worker) -> None:
        """Hand an idle worker to the longest-waiting query, or put it in the idle pool."""
        with self._lock:
            while self._waiting:
                loop, fut = self._waiting.popleft()
                if _call_soon(loop, self._deliver, fut, worker):
                    return
            self._idle.append(worker)

    def _deliver(self, fut: asyncio.Future[_Worker], worker: _Worker) -> None:
        if fut.done():  # its query timed out meanwhile
            self._release(worker)
        else:
            fut.set_result(worker)

    async def _acquire(self, deadline: float) -> _Worker:
        loop = asyncio.get_running_loop()
        with self._lock:
            if self._closed:
                raise StoreError(_SHUTTING_DOWN)
            if self._idle:
                return self._idle.popleft()
            fut: asyncio.Future[_Worker] = loop.create_future()
            self._waiting.append((loop, fut))
        try:
            async with asyncio.timeout(max(0.0, deadline - time.monotonic())):
                return await fut
        except TimeoutError:
            raise QueryTimeoutError(f"all {self.workers} query workers stayed busy for the {self.timeout_s:g} s "
                                    "time limit; retry later") from None

    def _replace(self, worker: _Worker) -> None:
        """Kill a worker and start another, on a thread (killing waits for the process)."""
        with self._lock:
            self._all.discard(worker)

        def replace() -> None:
            worker.kill()
            self._start()

        threading.Thread(target=replace, daemon=True).start()

    def _generation(self) -> tuple[int | None, bool]:
        """The store's write generation, and whether it is settled (no write in progress).

        The store bumps its generation before a write lands, so a view opened mid-write may miss it:
        such a view is keyed as unsettled, and the settled key that follows makes the worker reopen.
        Never waits for the write lock, so a long write cannot stall the queries.
        """
        lock = self.world.store.write_lock
        settled = lock.acquire(blocking=False)
        try:
            return self.world.store.generation, settled
        finally:
            if settled:
                lock.release()

    def _copy_spec(self, worker: _Worker, job: QueryJob) -> dict[str, Any] | None:
        """What the worker needs to answer from its copy of the job's home: the writes its copy lacks."""
        if job.home is None or job.revision is None:
            return None
        since = worker.copies.get(job.home)
        deltas = None if since is None else self.world.changes.between(job.home, since, job.revision)
        # Plain tuples: unpickling a Delta would make the worker import semantic_twin.world (and pinocchio).
        return {"home": job.home, "revision": job.revision, "since": since,
                "deltas": None if deltas is None else [tuple(d) for d in deltas]}

    async def run(self, job: QueryJob) -> QueryAnswer:
        deadline = time.monotonic() + self.timeout_s
        worker = await self._acquire(deadline)
        message = {"sparql": job.sparql, "default_graph": job.default_graph, "named_graphs": job.named_graphs,
                   "accept": job.accept, "max_result_bytes": self.max_result_bytes,
                   "generation": self._generation(), "copy": self._copy_spec(worker, job)}
        try:
            async with asyncio.timeout(max(0.0, deadline - time.monotonic())):  # no task per query, as wait_for makes
                status, a, b, rss, meta = await worker.exchange(message)
        except TimeoutError:
            self.killed += 1
            self._replace(worker)
            raise QueryTimeoutError(f"query exceeded the {self.timeout_s:g} s time limit; its worker was "
                                    "stopped") from None
        except (EOFError, OSError, pickle.UnpicklingError):
            self.killed += 1
            self._replace(worker)
            raise StoreError(_SHUTTING_DOWN if self._closed else
                             "the query worker died evaluating this query; it has been replaced") from None
        except BaseException:  # cancelled mid-exchange: the worker's pipe is in an unknown state
            self._replace(worker)
            raise
        if job.home is not None:
            worker.copies[job.home] = meta["copy_revision"]
        if rss > self.max_worker_rss:
            self._replace(worker)
        else:
            self._release(worker)
        if status == "ok":
            return QueryAnswer(a, b, meta["source"], meta["eval_ms"])
        raise _ERRORS.get(a, StoreError)(b)

    def close(self) -> None:
        """Stop every worker, busy ones too (their waiting requests get 503 at once)."""
        with self._lock:
            self._closed = True
            workers, self._all = self._all, set()
            waiting, self._waiting = self._waiting, deque()
        for worker in workers:
            worker.kill()
        for loop, fut in waiting:
            _call_soon(loop, self._fail, fut)

    @staticmethod
    def _fail(fut: asyncio.Future[_Worker]) -> None:
        if not fut.done():
            fut.set_exception(StoreError(_SHUTTING_DOWN))


def _call_soon(loop: asyncio.AbstractEventLoop, fn: Callable[..., None], *args: Any) -> bool:
    """Schedule fn(*args) on `loop` from any thread; False if that loop has closed (its query is gone)."""
    try:
        loop.call_soon_threadsafe(fn, *args)
        return True
    except RuntimeError:
        return False


def make_runner(world: World, *, timeout_s: float, max_abandoned: int = 2, workers: int = 2,
                isolation: str = "auto") -> ThreadRunner | ProcessRunner:
    """Worker processes for the embedded store on disk (`isolation='auto'` or 'process'), else threads."""
    path = world.store.path
    if isolation == "process" and path is None:
        raise ValueError("process isolation needs the embedded store on disk")
    if isolation != "thread" and path is not None:
        return ProcessRunner(world, Path(path), timeout_s=timeout_s, workers=workers)
    return ThreadRunner(world, timeout_s=timeout_s, max_abandoned=max_abandoned)


__all__ = ["ProcessRunner", "QueryAnswer", "QueryJob", "QueryRunner", "ThreadRunner", "make_runner"]
