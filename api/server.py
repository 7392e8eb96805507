"""`semantic-twin serve`: open the world (embedded or remote), make sure the paper lab exists, run uvicorn.

SIGTERM and SIGINT stop accepting connections, let in-flight requests finish (at most
`DRAIN_S`), close the world (snapshots written) and return 0.
"""

from __future__ import annotations

import argparse
import contextlib
import ipaddress
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from semantic_twin.sparql_guard import QueryLimits
from semantic_twin.world import World

from .app import create_app
from .auth import load_tokens, loopback_hosts
from .limits import Limits, guarded_h11

DEFAULT_HOME = "paper_lab"
DRAIN_S = 5  # in-flight requests get this long after SIGTERM; World.close() follows

# A hook runs after the world is open and before serving: `hook(world, args)` (e.g. the live Rerun
# stream behind `--rerun`, which subscribes through `world.add_listener`).
Extension = Callable[[World, argparse.Namespace], None]


def open_world(args: argparse.Namespace) -> World:
    """The embedded world at --data, or the world on the remote SPARQL store at --store; paper lab loaded."""
    store_url = getattr(args, "store", None)
    data = getattr(args, "data", None)
    # With --store the data directory only holds the ontology classification cache.
    world = World.open(Path(data) if data is not None else None, store_url=store_url or None,
                       robot_history_hz=float(getattr(args, "robot_history_hz", 10.0)))
    if DEFAULT_HOME not in world.homes():
        world.load_bundled_scene(DEFAULT_HOME)
    return world


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _server_class(on_signal: Callable[[], None]) -> type:
    import uvicorn

    class Server(uvicorn.Server):
        """uvicorn's server, except that a handled SIGTERM/SIGINT is not re-raised after the drain, and
        `on_signal` runs (on a thread) as soon as one arrives."""

        def handle_exit(self, sig: int, frame: object) -> None:
            super().handle_exit(sig, frame)  # type: ignore[arg-type]
            threading.Thread(target=on_signal, daemon=True).start()

        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            if threading.current_thread() is not threading.main_thread():
                yield
                return
            before = {sig: signal.signal(sig, self.handle_exit) for sig in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for sig, handler in before.items():
                    signal.signal(sig, handler)

    return Server


def run(args: argparse.Namespace, extensions: Sequence[Extension] = ()) -> int:
    """Serve the API until SIGTERM/SIGINT; the world is closed (and its snapshots written) on the way out."""
    import uvicorn

    token = getattr(args, "token", None) or os.environ.get("SEMANTIC_TWIN_TOKEN") or None
    auth_reads = bool(getattr(args, "auth_reads", False))
    tokens_file = getattr(args, "tokens", None)
    try:
        scoped = load_tokens(Path(tokens_file)) if tokens_file else []
    except ValueError as exc:
        print(f"semantic-twin serve: {exc}", file=sys.stderr)
        return 2
    if auth_reads and token is None and not scoped:
        print("semantic-twin serve: --auth-reads needs a token (--token or $SEMANTIC_TWIN_TOKEN)", file=sys.stderr)
        return 2
    host = getattr(args, "host", "127.0.0.1") or "127.0.0.1"
    port = int(getattr(args, "port", 8000) or 8000)
    loopback = _is_loopback(host)
    if not loopback:
        print(f"semantic-twin serve: warning: binding {host}, not loopback; the API is reachable from the network",
              file=sys.stderr)
    defaults = Limits()
    limits = Limits(max_connections=int(getattr(args, "max_connections", None) or defaults.max_connections),
                    max_anonymous_queries=int(getattr(args, "max_anonymous_queries", None)
                                              or defaults.max_anonymous_queries))
    qdefaults = QueryLimits()
    query_limits = QueryLimits(max_depth=int(getattr(args, "sparql_max_depth", None) or qdefaults.max_depth),
                               max_operators=int(getattr(args, "sparql_max_operators", None)
                                                 or qdefaults.max_operators),
                               service_allow=tuple(getattr(args, "sparql_service_allow", None) or ()),
                               service_connect_timeout_s=float(getattr(args, "sparql_service_connect_timeout", None)
                                                               or qdefaults.service_connect_timeout_s),
                               service_read_timeout_s=float(getattr(args, "sparql_service_read_timeout", None)
                                                            or qdefaults.service_read_timeout_s))
    extra_hosts = list(getattr(args, "allow_host", None) or [])
    allowed_hosts = ([*loopback_hosts(), *extra_hosts] if loopback else None)
    world = open_world(args)
    try:
        for hook in extensions:
            hook(world, args)
        app = create_app(world, token=token, auth_reads=auth_reads, scoped_tokens=scoped,
                         query_timeout_s=float(getattr(args, "query_timeout", 10.0) or 10.0), default_home=DEFAULT_HOME,
                         limits=limits, query_limits=query_limits, allowed_hosts=allowed_hosts,
                         query_workers=int(getattr(args, "query_workers", None) or 2))
        if token is None and not scoped:
            print("semantic-twin serve: no token configured: writes are refused (set --token or $SEMANTIC_TWIN_TOKEN)",
                  file=sys.stderr)
        config = uvicorn.Config(app, host=host, port=port, log_level=getattr(args, "log_level", "warning"),
                                access_log=False, http=guarded_h11(limits), timeout_graceful_shutdown=DRAIN_S,
                                timeout_keep_alive=5)
        # Running queries are stopped at once (503) rather than left to outlast the drain.
        _server_class(app.state.query_runner.close)(config).run()
    finally:
        world.close()
    return 0


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, not {text!r}")
    return n


def _seconds(text: str) -> float:
    try:
        s = float(text)
    except ValueError:
        s = 0.0
    if not (s > 0 and math.isfinite(s)):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, not {text!r}")
    return s


def add_arguments(serve: argparse.ArgumentParser) -> None:
    """The hardening options of `semantic-twin serve` (docs/api.md, "Limits and security")."""
    serve.add_argument("--tokens", default=None, metavar="FILE",
                       help="TOML file of tokens scoped to homes and rights ([tokens.NAME] token, homes, rights)")
    serve.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                       help="also accept this Host header (a loopback server accepts only 127.0.0.1, localhost, ::1)")
    serve.add_argument("--sparql-service-allow", action="append", default=[], metavar="URL",
                       help="allow SERVICE and LOAD to reach this endpoint (exact URL, or a prefix ending in '/')")
    serve.add_argument("--sparql-service-connect-timeout", type=_seconds, default=None, metavar="S",
                       help=f"connect timeout of an allowed endpoint (default {QueryLimits().service_connect_timeout_s:g} s)")
    serve.add_argument("--sparql-service-read-timeout", type=_seconds, default=None, metavar="S",
                       help=f"read timeout of an allowed endpoint (default {QueryLimits().service_read_timeout_s:g} s)")
    serve.add_argument("--sparql-max-depth", type=_positive, default=None,
                       help=f"bracket nesting limit of SPARQL text (default {QueryLimits().max_depth})")
    serve.add_argument("--sparql-max-operators", type=_positive, default=None,
                       help=f"chained-operator limit of SPARQL text (default {QueryLimits().max_operators})")
    serve.add_argument("--query-workers", type=_positive, default=None, help="SPARQL worker processes (default 2)")
    serve.add_argument("--max-connections", type=_positive, default=None,
                       help=f"open connections at most (default {Limits().max_connections})")
    serve.add_argument("--max-anonymous-queries", type=_positive, default=None,
                       help=f"anonymous SPARQL requests in flight at most (default {Limits().max_anonymous_queries})")
