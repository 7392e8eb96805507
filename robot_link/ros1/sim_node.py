"""`semantic-twin sim-robot` on ROS 1: the simulated TIAGo as a node, publishing like the real robot."""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from pathlib import Path

import rospy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory

from ..pose import pose2d
from ..sim import RATE_HZ, CommandError, Pose2D, SimTiago
from ..tiago import Topics, urdf_limits
from .args import topic_args, topics_from
from .convert import set_pose, trajectory_points, transform
from .master import master_up, restart_when_master_returns, start_node

log = logging.getLogger("robot_link.sim")
NODE = "sim_tiago"
LOG_FORMAT = "%(asctime)s sim-robot %(levelname)s %(message)s"


class SimNode:
    """Publishes /joint_states (100 Hz), odometry and odom → base_footprint (50 Hz), /amcl_pose and map → odom
    (1 Hz), and drives the simulated robot from the arm/torso/head/hand commands and the navigation goal."""

    def __init__(self, sim: SimTiago, topics: Topics, speed: float = 1.0) -> None:
        self.sim, self.topics, self.speed = sim, topics, speed
        self.lock = threading.Lock()
        self.pub_js = rospy.Publisher(topics.joint_states, JointState, queue_size=10)
        self.pub_odom = rospy.Publisher(topics.odom, Odometry, queue_size=10)
        self.pub_tf = rospy.Publisher(topics.tf, TFMessage, queue_size=10)
        self.pub_amcl = rospy.Publisher(topics.amcl_pose, PoseWithCovarianceStamped, queue_size=1, latch=True)
        for controller in ("arm", "torso", "head", "hand"):
            rospy.Subscriber(topics.command_topic(controller), JointTrajectory, self._on_trajectory, queue_size=10)
        rospy.Subscriber(topics.goal, PoseStamped, self._on_goal, queue_size=10)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        with self.lock:
            try:
                self.sim.follow(msg.joint_names, trajectory_points(msg))
            except CommandError as exc:
                log.error("trajectory refused: %s", exc)

    def _on_goal(self, msg: PoseStamped) -> None:
        if msg.header.frame_id.lstrip("/") != "map":
            log.error("goal refused: frame %r, not map", msg.header.frame_id)
            return
        with self.lock:
            self.sim.move_base(pose2d(msg.pose))

    def spin(self) -> None:
        period = 1.0 / RATE_HZ
        tick, next_t, last_check = 0, time.monotonic(), time.monotonic()
        while not rospy.is_shutdown():
            with self.lock:
                self.sim.step(period * self.speed)
                self._publish(tick)
            tick += 1
            next_t += period
            now = time.monotonic()
            if now - last_check > 1.0:
                last_check = now
                if not master_up(NODE):
                    restart_when_master_returns(NODE)
            time.sleep(max(0.0, next_t - time.monotonic()))

    def _publish(self, tick: int) -> None:
        sim, stamp = self.sim, rospy.Time.now()
        js = JointState()
        js.header.stamp = stamp
        js.name = list(sim.joints)
        js.position = list(sim.joints.values())
        self.pub_js.publish(js)
        if sim.odom_due(tick):
            odom = Odometry()
            odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, "odom", "base_footprint"
            set_pose(odom.pose.pose, sim.odom_T_base)
            odom.twist.twist.linear.x, odom.twist.twist.angular.z = sim.velocity
            self.pub_odom.publish(odom)
            self.pub_tf.publish(TFMessage([transform(stamp, "odom", "base_footprint", sim.odom_T_base)]))
        if sim.amcl_due(tick):
            amcl_T_base = sim.amcl_pose()
            msg = PoseWithCovarianceStamped()
            msg.header.stamp, msg.header.frame_id = stamp, "map"
            set_pose(msg.pose.pose, amcl_T_base)
            self.pub_amcl.publish(msg)
            self.pub_tf.publish(TFMessage([transform(stamp, "map", "odom", amcl_T_base.compose(sim.odom_T_base.inverse()))]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sim-robot", description=__doc__)
    parser.add_argument("--urdf", type=Path, required=True)
    parser.add_argument("--x", type=float, default=0.0)
    parser.add_argument("--y", type=float, default=0.0)
    parser.add_argument("--yaw", type=float, default=0.0)
    parser.add_argument("--amcl-noise-m", type=float, default=0.0)
    parser.add_argument("--amcl-noise-rad", type=float, default=0.0)
    parser.add_argument("--speed", type=float, default=1.0, help="robot seconds per wall second")
    topic_args(parser)
    args = parser.parse_args(argv)
    sim = SimTiago.at(urdf_limits(args.urdf), Pose2D(args.x, args.y, args.yaw),
                      amcl_noise_m=args.amcl_noise_m, amcl_noise_rad=args.amcl_noise_rad)
    start_node(NODE, LOG_FORMAT)
    node = SimNode(sim, topics_from(args), speed=args.speed)
    log.info("simulated TIAGo at (%.2f, %.2f, yaw %.2f) publishing", args.x, args.y, args.yaw)
    try:
        node.spin()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
