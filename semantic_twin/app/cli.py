"""The `semantic-twin` command line: demo (the main job), serve, replay / compact of a home's history, and the
robot link (sim-robot, ros1-bridge, replay-bag; the optional `robot_link` package, imported only by these commands)."""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import NoReturn

from .. import __version__
from ..errors import TwinError
from ..world import World
from .report import planning_report

DEFAULT_HOME = "paper_lab"


def open_world_with_lab(data_dir: Path | None) -> World:
    """Open the embedded world and make sure the paper lab is loaded in it."""
    world = World.open(data_dir)
    if DEFAULT_HOME not in world.homes():
        world.load_bundled_scene(DEFAULT_HOME)
    return world


def _demo(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory(prefix="semantic-twin-") as tmp:
        data_dir = args.data if args.data is not None else Path(tmp)
        world = open_world_with_lab(data_dir)
        try:
            print(planning_report(world, DEFAULT_HOME))
            if args.rrd is not None:
                _record(world, args)
            if args.execute:
                _execute(world)
        finally:
            world.close()
    return 0


def _execute(world: World) -> None:
    """Heat the cup on the in-process simulated TIAGo (simulated time), the twin following each step."""
    from robot_link.execute import execute, execution_report

    from ..tasks import TaskRequest

    print("\n" + execution_report(execute(world, DEFAULT_HOME, TaskRequest("heat", "cup"))))


def _sim_robot(args: argparse.Namespace) -> int:
    if "--in-process" in args.args:
        from robot_link.inprocess import main as in_process

        return in_process([a for a in args.args if a != "--in-process"])
    from robot_link.launch import run_node, sim_argv

    return run_node("sim_node", sim_argv(args.args))


def _ros1_bridge(args: argparse.Namespace) -> int:
    from robot_link.launch import run_node

    return run_node("bridge_node", args.args)


def _replay_bag(args: argparse.Namespace) -> int:
    from robot_link.bag import main as replay

    return replay(args.args)


def _robot_link_commands(sub: argparse._SubParsersAction) -> None:
    """sim-robot, ros1-bridge and replay-bag: their own parsers take the arguments (--help lists them)."""
    for name, func, what in (
            ("sim-robot", _sim_robot, "a simulated TIAGo: a ROS 1 node, or --in-process straight to the twin"),
            ("ros1-bridge", _ros1_bridge, "stream a ROS 1 robot's state into the twin, its commands out"),
            ("replay-bag", _replay_bag, "replay a ROS 1 .bag or ROS 2 .mcap/.db3 recording into the twin")):
        p = sub.add_parser(name, help=what, add_help=False)
        p.add_argument("args", nargs=argparse.REMAINDER, help="the command's own options (see its --help)")
        p.set_defaults(func=func)


def _record(world: World, args: argparse.Namespace) -> None:
    """The demo's Rerun recording (--rrd), then --view / --serve-web on 127.0.0.1."""
    from .demo import record_demo

    summary = record_demo(world, DEFAULT_HOME, args.rrd)
    grasp = "approach then grasp" if summary.grasp_ok else f"not planned ({summary.grasp_reason})"
    plan = f"{len(summary.plan_steps)} plan steps" if summary.plan_steps else f"no plan ({summary.plan_skipped})"
    print(f"\nRerun recording: {args.rrd} ({summary.end_time:.1f} s of timeline; cup grasp {grasp}; {plan})")
    if args.view or args.serve_web:
        from ..viz.viewer import serve_web, spawn_viewer

        if args.view:
            spawn_viewer(args.rrd)
        if args.serve_web:
            serve_web(args.rrd, port=args.rerun_port, web_port=args.web_port)


def _serve(args: argparse.Namespace) -> int:
    from .serve import serve

    return serve(args)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def port(text: str) -> int:
    """A TCP port number, 1-65535."""
    n = int(text) if text.isdigit() else -1
    if not 1 <= n <= 65535:
        raise argparse.ArgumentTypeError(f"a port is a number from 1 to 65535, not {text!r}")
    return n


def seconds(text: str) -> float:
    """A positive, finite number of seconds."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"a time limit is a positive number of seconds, not {text!r}")
    return v


def recording_path(text: str) -> Path:
    """Where to write a Rerun recording: its directory must exist."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory; give a file name such as {path / 'twin.rrd'}")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"directory {path.parent} does not exist (create it, or choose another path)")
    return path


def _replay(args: argparse.Namespace) -> int:
    from ..times import parse_time
    from ..viz.replay import replay

    start = parse_time(args.t_from, "--from") if args.t_from is not None else None
    end = parse_time(args.t_to, "--to") if args.t_to is not None else None
    world = World.open(args.data)
    try:
        summary = replay(world, args.home, args.rrd, start=start, end=end)
    finally:
        world.close()
    print(f"{args.rrd}: {summary.events} events, {summary.robot_samples} robot samples, "
          f"{summary.end - summary.start:.1f} s of wall-clock time")
    return 0


def _compact(args: argparse.Namespace) -> int:
    import time

    from ..times import parse_time

    before = parse_time(args.before, "--before") if args.before is not None else time.time() - 3600.0
    world = World.open(args.data)
    try:
        kept, dropped = world.compact(args.home, before=before, hz=args.hz)
    finally:
        world.close()
    print(f"home {args.home}: {dropped} robot samples dropped, {kept} events kept")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="semantic-twin", description=__doc__)
    parser.add_argument("--version", action="version", version=f"semantic-twin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="load the paper lab, reason, answer the planning questions")
    demo.add_argument("--data", type=Path, default=None, help="keep the embedded store in this directory")
    demo.add_argument("--rrd", type=recording_path, default=Path("twin.rrd"),
                      help="write the Rerun recording here (default ./twin.rrd)")
    demo.add_argument("--no-rrd", dest="rrd", action="store_const", const=None, help="do not write a recording")
    demo.add_argument("--no-execute", dest="execute", action="store_false",
                      help="do not execute heat(cup) on the simulated robot")
    demo.add_argument("--view", action="store_true", help="open the recording in a native Rerun viewer")
    demo.add_argument("--serve-web", action="store_true",
                      help="serve the recording to the Rerun web viewer on 127.0.0.1 (Ctrl-C to stop)")
    demo.add_argument("--web-port", type=port, default=9090, help="web viewer port for --serve-web (default 9090)")
    demo.add_argument("--rerun-port", type=port, default=9876, help="Rerun gRPC port for --serve-web (default 9876)")
    demo.set_defaults(func=_demo)
    serve = sub.add_parser("serve", help="serve the REST API and the SPARQL endpoint")
    serve.add_argument("--data", type=Path, default=Path("data"), help="embedded store directory (default ./data)")
    serve.add_argument("--store", default=None, help="URL of a remote SPARQL 1.1 store instead of the embedded one; several, comma-separated, "
                       "make a fleet (each home on one of them; see docs/ARCHITECTURE.md, Scale-out)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=port, default=8000)
    serve.add_argument("--token", default=None, help="bearer token for writes (default: $SEMANTIC_TWIN_TOKEN)")
    serve.add_argument("--auth-reads", action="store_true", help="require the token for reads too")
    serve.add_argument("--query-timeout", type=seconds, default=10.0, help="SPARQL query time limit in seconds")
    serve.add_argument("--rerun", nargs="?", const="rerun+http://127.0.0.1:9876/proxy", default=None, metavar="URL",
                       help="stream world changes live to a Rerun viewer (default URL rerun+http://127.0.0.1:9876/proxy)")
    serve.add_argument("--robot-history-hz", type=float, default=10.0, metavar="HZ",
                       help="robot states kept in the history per second (default 10; 0 keeps every message)")
    from api.server import add_arguments

    add_arguments(serve)
    serve.set_defaults(func=_serve, subparser=serve)
    demo.set_defaults(subparser=demo)
    replay = sub.add_parser("replay", help="write a home's recorded history to a Rerun recording")
    replay.add_argument("--data", type=Path, required=True, help="embedded store directory (the server stopped)")
    replay.add_argument("--home", default=DEFAULT_HOME)
    replay.add_argument("--from", dest="t_from", default=None, help="start (RFC 3339 or epoch s; default: the first event)")
    replay.add_argument("--to", dest="t_to", default=None, help="end (default: the last event)")
    replay.add_argument("--rrd", type=Path, required=True, help="the .rrd file to write")
    replay.set_defaults(func=_replay)
    compact = sub.add_parser("compact", help="thin a home's old robot samples (object changes are all kept)")
    compact.add_argument("--data", type=Path, required=True, help="embedded store directory (the server stopped)")
    compact.add_argument("--home", default=DEFAULT_HOME)
    compact.add_argument("--before", default=None, help="thin samples older than this (default: one hour ago)")
    compact.add_argument("--hz", type=float, default=1.0, help="samples per second to keep (default 1)")
    compact.set_defaults(func=_compact)
    _robot_link_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if hasattr(args, "args"):
        args.args = rest + args.args  # the robot-link commands parse their own options
    elif rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    if args.command == "demo" and args.rrd is None and (args.view or args.serve_web):
        args.subparser.error("--view and --serve-web show the recording, so they cannot go with --no-rrd")
    try:
        return int(args.func(args) or 0)
    except TwinError as exc:
        print(f"semantic-twin: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
