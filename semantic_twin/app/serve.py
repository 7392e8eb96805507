"""`semantic-twin serve`: check the address, attach the live Rerun stream if asked, say where, run the API."""

from __future__ import annotations

import argparse
import socket
import sys
from collections.abc import Callable

from ..errors import AddressInUseError
from ..world import World


def check_bindable(host: str, port: int) -> None:
    """Raise AddressInUseError unless a TCP server could bind (host, port) right now."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            raise AddressInUseError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None


def announce(world: World, args: argparse.Namespace) -> None:
    """The start-up line: where the API answers and what it serves."""
    host = f"[{args.host}]" if ":" in args.host else args.host
    base = f"http://{host}:{args.port}"
    homes = world.homes()
    print(f"semantic-twin serve: {base} (API docs {base}/docs; homes: {', '.join(homes) or 'none'}; Ctrl-C to stop)",
          flush=True)


def stream_to_rerun(world: World, args: argparse.Namespace) -> None:
    """Stream the served home's changes to the Rerun viewer at --rerun (warns and goes on if none answers)."""
    from ..viz.live import attach_from_args

    attach_from_args(world, args)  # the world's listener list keeps the streamer alive


def serve(args: argparse.Namespace) -> int:
    """Serve the REST API and SPARQL endpoint on args.host:args.port until interrupted."""
    from api.server import run

    check_bindable(args.host, args.port)
    extensions: list[Callable[[World, argparse.Namespace], None]] = []
    if args.rerun:
        extensions.append(stream_to_rerun)
    extensions.append(announce)
    try:
        return run(args, extensions)
    except KeyboardInterrupt:
        print("semantic-twin serve: stopped", file=sys.stderr)
        return 0
