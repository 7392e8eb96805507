"""`semantic-twin serve`: open the world (embedded or remote), make sure the paper lab exists, run uvicorn."""

from __future__ import annotations

import argparse
import ipaddress
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from semantic_twin.world import World

from .app import create_app

DEFAULT_HOME = "paper_lab"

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


def run(args: argparse.Namespace, extensions: Sequence[Extension] = ()) -> int:
    """Serve the API until interrupted; the world is closed (and its snapshots written) on the way out."""
    import uvicorn

    token = getattr(args, "token", None) or os.environ.get("SEMANTIC_TWIN_TOKEN") or None
    auth_reads = bool(getattr(args, "auth_reads", False))
    if auth_reads and token is None:
        print("semantic-twin serve: --auth-reads needs a token (--token or $SEMANTIC_TWIN_TOKEN)", file=sys.stderr)
        return 2
    host = getattr(args, "host", "127.0.0.1") or "127.0.0.1"
    port = int(getattr(args, "port", 8000) or 8000)
    if not _is_loopback(host):
        print(f"semantic-twin serve: warning: binding {host}, not loopback; the API is reachable from the network",
              file=sys.stderr)
    world = open_world(args)
    for hook in extensions:
        hook(world, args)
    app = create_app(world, token=token, auth_reads=auth_reads,
                     query_timeout_s=float(getattr(args, "query_timeout", 10.0) or 10.0), default_home=DEFAULT_HOME)
    if token is None:
        print("semantic-twin serve: no token configured: writes are refused (set --token or $SEMANTIC_TWIN_TOKEN)",
              file=sys.stderr)
    try:
        uvicorn.run(app, host=host, port=port, log_level=getattr(args, "log_level", "warning"),
                    access_log=False)
    finally:
        world.close()
    return 0
