"""`semantic-twin sim-robot --in-process`: the simulated TIAGo without ROS, talking to the twin directly.

The same core as the ROS node; the base pose it reports goes through the same AMCL + odometry tracker
as the bridge's, so the twin sees what it would see from a real robot."""

from __future__ import annotations

import argparse
import logging
import threading
import time
from typing import Any

from .pose import BaseTracker
from .sim import RATE_HZ, CommandError, Pose2D, SimTiago
from .tiago import CONTROLLER_OF_KIND, tiago_urdf, urdf_limits
from .twin import StateSender, TwinLink, TwinRefused, TwinUnavailable, partial

log = logging.getLogger("robot_link.inprocess")


class SimRobot:
    """A SimTiago that takes twin commands and reports twin states (odometry 50 Hz, AMCL 1 Hz, like the node)."""

    def __init__(self, sim: SimTiago) -> None:
        self.sim = sim
        self.base = BaseTracker()
        self._tick = 0

    def apply(self, command: dict[str, Any]) -> None:
        """Start a twin command (as claimed: kind, trajectory / goal / targets)."""
        kind = command["kind"]
        if kind in CONTROLLER_OF_KIND:
            t = command["trajectory"]
            self.sim.follow(t["joint_names"], t["points"])
        elif kind == "gripper":
            targets = command["targets"]
            self.sim.follow(list(targets), [{"positions": list(targets.values()),
                                             "time_from_start": command["duration_s"]}])
        elif kind == "move_base":
            g = command["goal"]
            self.sim.move_base(Pose2D(g["x"], g["y"], g["yaw"]))
        else:
            raise CommandError(f"unknown command kind {kind!r}")

    def step(self, dt: float = 1.0 / RATE_HZ) -> dict[str, Any] | None:
        """Advance the robot; the state the twin gets now (None before the first AMCL pose)."""
        sim = self.sim
        sim.step(dt)
        if sim.odom_due(self._tick):
            self.base.on_odom(sim.time, sim.odom_T_base)
        if sim.amcl_due(self._tick):
            self.base.on_amcl(sim.time, sim.amcl_pose())
        self._tick += 1
        pose = self.base.map_T_base
        return None if pose is None else {"joints": dict(sim.joints), "base": pose.as_dict()}


def run(robot: SimRobot, twin: TwinLink, *, speed: float = 1.0, stop: threading.Event | None = None) -> None:
    """Step at 100 Hz, stream the state, and apply claimed commands, until `stop` is set."""
    stop = stop or threading.Event()
    sender = StateSender(partial(twin.another().put_state))
    lock = threading.Lock()

    def commands() -> None:
        while not stop.is_set():
            try:
                claimed = twin.claim(wait_s=0.5)
            except (TwinUnavailable, TwinRefused):
                stop.wait(0.5)
                continue
            for c in claimed["commands"]:
                with lock:
                    try:
                        robot.apply(c)
                    except (CommandError, KeyError) as exc:
                        twin.report(c["id"], "failed", f"the simulated robot refused it: {exc}")
    threading.Thread(target=commands, name="sim-commands", daemon=True).start()
    period = 1.0 / RATE_HZ
    next_t = time.monotonic()
    while not stop.is_set():
        with lock:
            state = robot.step(period * speed)
        if state is not None:
            sender.offer({"time": time.time(), **state})
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))
    sender.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="semantic-twin sim-robot --in-process", description=__doc__)
    parser.add_argument("--twin", required=True, help="the twin's base URL, e.g. http://127.0.0.1:8000")
    parser.add_argument("--token", default=None)
    parser.add_argument("--home", required=True)
    parser.add_argument("--robot", default="tiago")
    parser.add_argument("--x", type=float, default=0.0)
    parser.add_argument("--y", type=float, default=0.0)
    parser.add_argument("--yaw", type=float, default=0.0)
    parser.add_argument("--amcl-noise-m", type=float, default=0.0)
    parser.add_argument("--speed", type=float, default=1.0, help="robot seconds per wall second")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s sim-robot %(levelname)s %(message)s")
    sim = SimTiago.at(urdf_limits(tiago_urdf()), Pose2D(args.x, args.y, args.yaw), amcl_noise_m=args.amcl_noise_m)
    try:
        run(SimRobot(sim), TwinLink(args.twin, args.token, args.home, args.robot), speed=args.speed)
    except KeyboardInterrupt:
        pass
    return 0
