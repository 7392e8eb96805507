"""`semantic-twin ros1-bridge`: the robot's ROS 1 topics into the twin, the twin's commands onto ROS 1."""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from typing import Any

import rosgraph
import rospy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory

from ..sim import Pose2D
from ..state import RobotState
from ..tiago import CONTROLLER_OF_KIND, Topics
from ..twin import StateSender, TwinLink, TwinRefused, TwinUnavailable, partial
from .convert import goal, joint_trajectory
from .master import master_up, restart_when_master_returns, start_node
from .args import topic_args, topics_from

log = logging.getLogger("robot_link.bridge")
NODE = "twin_bridge"
LOG_FORMAT = "%(asctime)s ros1-bridge %(levelname)s %(message)s"
SUBSCRIBER_WAIT_S = 2.0  # how long a command waits for its controller to connect before it is failed


class Bridge:
    """Subscribes the state topics and streams the state; claims commands and publishes them."""

    def __init__(self, twin: TwinLink, topics: Topics) -> None:
        self.twin, self.topics = twin, topics
        self.state = RobotState(topics)
        self.lock = threading.Lock()
        self.sender = StateSender(partial(twin.another().stream().send_one))
        self.in_flight: set[str] = set()
        types = {topics.joint_states: JointState, topics.odom: Odometry, topics.amcl_pose: PoseWithCovarianceStamped,
                 topics.tf: TFMessage}
        for topic, msg_type in types.items():
            rospy.Subscriber(topic, msg_type, self._on, callback_args=topic, queue_size=100, tcp_nodelay=True)
        self.pubs = {c: rospy.Publisher(topics.command_topic(c), JointTrajectory, queue_size=10)
                     for c in ("arm", "torso", "head", "hand")}
        self.pub_goal = rospy.Publisher(topics.goal, PoseStamped, queue_size=10)

    def _on(self, msg: Any, topic: str) -> None:
        with self.lock:
            changed = self.state.on(topic, msg)
            out = self.state.message() if changed else None
        if out is not None:
            self.sender.offer(out)

    def publish(self, command: dict[str, Any]) -> None:
        """Put one twin command on its ROS topic, once something subscribes to it (ValueError if nothing does)."""
        kind = command["kind"]
        if kind in CONTROLLER_OF_KIND:
            traj = command["trajectory"]
            pub, msg = self.pubs[CONTROLLER_OF_KIND[kind]], joint_trajectory(traj["joint_names"], traj["points"])
        elif kind == "gripper":  # the twin names the hand posture's joint targets
            targets = command["targets"]
            pub, msg = self.pubs["hand"], joint_trajectory(list(targets), [{"positions": list(targets.values()),
                                                                            "time_from_start": command["duration_s"]}])
        elif kind == "move_base":
            g = command["goal"]
            pub, msg = self.pub_goal, goal(Pose2D(g["x"], g["y"], g["yaw"]))
        else:
            raise ValueError(f"unknown command kind {kind!r}")
        # ROS 1 drops what is published before a subscriber has connected: a command sent right after
        # the bridge (or the controller) started was lost and the robot never moved (seen in CI).
        deadline = time.monotonic() + SUBSCRIBER_WAIT_S
        while pub.get_num_connections() == 0:
            if time.monotonic() > deadline:
                raise ValueError(f"nothing subscribes to {pub.resolved_name} after {SUBSCRIBER_WAIT_S:g} s")
            time.sleep(0.01)
        pub.publish(msg)

    def commands(self) -> None:
        """Claim queued commands from the twin and publish them, until shutdown; watch the master meanwhile."""
        while not rospy.is_shutdown():
            if not master_up(NODE):
                self._fail_in_flight(f"ROS master {rosgraph.get_master_uri()} went away while the command ran")
                self.sender.close()
                restart_when_master_returns(NODE)
            try:
                claimed = self.twin.claim(wait_s=0.5)
            except TwinUnavailable:
                time.sleep(0.5)
                continue
            except TwinRefused as exc:
                log.error("twin refused the command claim: %s", exc)
                time.sleep(1.0)
                continue
            for command in claimed["commands"]:
                self._send(command)
            self.in_flight = set(claimed["active"])

    def _send(self, command: dict[str, Any]) -> None:
        try:
            self.publish(command)
            log.info("published command %s (%s)", command["id"], command["kind"])
        except (KeyError, TypeError, ValueError) as exc:
            self._report(command["id"], f"the bridge could not publish it: {exc}")

    def _fail_in_flight(self, reason: str) -> None:
        for cid in sorted(self.in_flight):
            self._report(cid, reason)
        self.in_flight.clear()

    def _report(self, cid: str, reason: str) -> None:
        try:
            self.twin.report(cid, "failed", reason)
        except (TwinUnavailable, TwinRefused) as exc:
            log.error("could not report command %s failed (%s): %s", cid, reason, exc)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ros1-bridge", description=__doc__)
    parser.add_argument("--twin", required=True, help="the twin's base URL, e.g. http://127.0.0.1:8000")
    parser.add_argument("--token", default=None, help="the twin's bearer token")
    parser.add_argument("--home", required=True)
    parser.add_argument("--robot", default="tiago")
    topic_args(parser)
    args = parser.parse_args(argv)
    twin = TwinLink(args.twin, args.token, args.home, args.robot)
    start_node(NODE, LOG_FORMAT)
    bridge = Bridge(twin, topics_from(args))
    log.info("bridging robot %s of home %s to %s", args.robot, args.home, args.twin)
    try:
        bridge.commands()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
