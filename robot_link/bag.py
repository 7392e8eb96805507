"""`semantic-twin replay-bag`: a ROS 1 `.bag` or ROS 2 `.mcap` / `.db3` recording into the twin, through the
same state assembly as the live bridge, each state carrying the bag's timestamp."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .state import RobotState
from .tiago import Topics
from .twin import TwinLink, partial

log = logging.getLogger("robot_link.bag")
# As fast as possible, states go BATCH to a WebSocket frame, two frames in flight: the twin applies one
# batch while the next is read from the bag (one frame per state costs the twin a round trip each).
BATCH = 100


class BagError(ValueError):
    """A recording that cannot be read (missing, unknown format, no robot topics)."""


@dataclass(frozen=True)
class ReplayStats:
    """What a replay did: messages read, states sent, the bag's span and the wall time it took (s)."""

    messages: int
    states: int
    bag_start: float
    bag_end: float
    wall_s: float

    @property
    def speedup(self) -> float:
        """Bag seconds replayed per wall second."""
        return (self.bag_end - self.bag_start) / self.wall_s if self.wall_s > 0 else float("inf")


def bag_paths(path: Path) -> list[Path]:
    """What rosbags opens for a file: a .bag itself, a ROS 2 bag's directory (or its .mcap / .db3 inside it)."""
    if not path.exists():
        raise BagError(f"no such recording: {path}")
    if path.is_dir() or path.suffix == ".bag":
        return [path]
    if path.suffix in (".mcap", ".db3"):
        return [path.parent if (path.parent / "metadata.yaml").exists() else path]
    raise BagError(f"{path}: not a ROS 1 .bag, a ROS 2 .mcap / .db3, or a ROS 2 bag directory")


def messages(path: Path, topics: tuple[str, ...]) -> Iterator[tuple[str, int, Any]]:
    """(topic, bag time in ns, decoded message) for the given topics, in bag-time order."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    try:
        with AnyReader(bag_paths(path), default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            if not conns:
                have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
                raise BagError(f"{path}: none of the robot topics {', '.join(topics)} (the bag has: {have})")
            for conn, t_ns, raw in reader.messages(connections=conns):
                yield conn.topic, t_ns, reader.deserialize(raw, conn.msgtype)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises its own reader errors for truncated or foreign files
        raise BagError(f"{path}: cannot read the recording: {exc}") from exc


def replay(path: Path, send: Callable[[dict[str, Any]], None], *, topics: Topics = Topics(),
           rate: float | None = 1.0, max_hz: float | None = None) -> ReplayStats:
    """Send the robot's state as the bridge would (paced by joint states); `rate` × real time, or as fast as
    possible (None); with max_hz, at most max_hz states per second of bag time (and always the last one)."""
    if rate is not None and not rate > 0:
        raise BagError("--rate must be positive")
    if max_hz is not None and not max_hz > 0:
        raise BagError("--hz must be positive")
    gap = 1.0 / max_hz if max_hz else 0.0
    sent_at = -float("inf")
    held: dict[str, Any] | None = None
    state = RobotState(topics)
    n_msgs = n_states = 0
    first: int | None = None
    last = 0
    wall0 = time.perf_counter()
    for topic, t_ns, msg in messages(path, state.topic_names):
        first = t_ns if first is None else first
        last = t_ns
        n_msgs += 1
        if rate is not None:
            ahead = (t_ns - first) * 1e-9 / rate - (time.perf_counter() - wall0)
            if ahead > 0:
                time.sleep(ahead)
        if state.on(topic, msg):
            out = state.message()
            if out is None:
                continue
            if out["time"] - sent_at >= gap - 1e-4:  # stamps near 1.7e9 s resolve to ~0.2 µs
                send(out)
                n_states += 1
                sent_at, held = out["time"], None
            else:
                held = out
    if held is not None:
        send(held)
        n_states += 1
    return ReplayStats(n_msgs, n_states, (first or 0) * 1e-9, last * 1e-9, time.perf_counter() - wall0)


def replay_to(twin: TwinLink, path: Path, *, topics: Topics = Topics(), rate: float | None = 1.0,
              max_hz: float | None = None) -> ReplayStats:
    """`replay` into the twin over the robot's state WebSocket, only what changed in each state (with rate
    None in batches of BATCH); the wall time includes the twin's answer to the last state."""
    stream = twin.stream(window=2 if rate is None else 1)
    size = BATCH if rate is None else 1
    batch: list[dict[str, Any]] = []

    def put(state: dict[str, Any]) -> None:
        batch.append(state)
        if len(batch) >= size:
            stream.send(batch)
            batch.clear()
    wall0 = time.perf_counter()
    try:
        stats = replay(path, partial(put), topics=topics, rate=rate, max_hz=max_hz)
        if batch:
            stream.send(batch)
        stream.flush()
    finally:
        stream.close()
    return replace(stats, wall_s=time.perf_counter() - wall0)


def main(argv: list[str] | None = None) -> int:
    from .ros1.args import topic_args, topics_from

    parser = argparse.ArgumentParser(prog="semantic-twin replay-bag", description=__doc__)
    parser.add_argument("file", type=Path, help="a ROS 1 .bag, a ROS 2 .mcap / .db3, or a ROS 2 bag directory")
    parser.add_argument("--twin", required=True, help="the twin's base URL, e.g. http://127.0.0.1:8000")
    parser.add_argument("--token", default=None)
    parser.add_argument("--home", required=True)
    parser.add_argument("--robot", default="tiago")
    pace = parser.add_mutually_exclusive_group()
    pace.add_argument("--rate", type=float, default=1.0, help="playback speed, × real time (default 1)")
    pace.add_argument("--max-rate", action="store_true", help="as fast as the twin takes it")
    parser.add_argument("--hz", type=float, default=None,
                        help="send at most this many states per second of bag time (default: every one)")
    topic_args(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s replay-bag %(levelname)s %(message)s")
    twin = TwinLink(args.twin, args.token, args.home, args.robot)
    try:
        stats = replay_to(twin, args.file, topics=topics_from(args), rate=None if args.max_rate else args.rate,
                          max_hz=args.hz)
    except BagError as exc:
        print(f"semantic-twin replay-bag: {exc}", file=sys.stderr)
        return 2
    print(f"replayed {stats.messages} messages as {stats.states} states: {stats.bag_end - stats.bag_start:.2f} s "
          f"of bag in {stats.wall_s:.2f} s ({stats.speedup:.1f}× real time)")
    return 0
