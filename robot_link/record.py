"""Record the simulated TIAGo into a bag (ROS 1 `.bag`, ROS 2 `.mcap` or `.db3`) with the topics the real
robot publishes: a recording to replay without a robot, at the sim's rates (joint states 100 Hz, odometry
and odom → base_footprint 50 Hz, AMCL and map → odom 1 Hz)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .pose import quaternion_of
from .sim import RATE_HZ, Pose2D, SimTiago
from .tiago import Topics

FORMATS = ("bag", "mcap", "db3")
TF_MESSAGE_DEF = "geometry_msgs/TransformStamped[] transforms"


class _Types:
    """Message constructors of one type store."""

    def __init__(self, ros1: bool) -> None:
        from rosbags.typesys import Stores, get_typestore, get_types_from_msg

        self.ros1 = ros1
        self.store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if ros1:  # Noetic's store lacks tf2_msgs/TFMessage
            self.store.register(get_types_from_msg(TF_MESSAGE_DEF, "tf2_msgs/msg/TFMessage"))
        self.t = self.store.types

    def header(self, t: float, frame: str) -> Any:
        stamp = self.t["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t - int(t)) * 1e9)) % 10**9)
        H = self.t["std_msgs/msg/Header"]
        return H(seq=0, stamp=stamp, frame_id=frame) if self.ros1 else H(stamp=stamp, frame_id=frame)

    def pose(self, p: Pose2D) -> Any:
        x, y, z, w = quaternion_of(p.yaw)
        return self.t["geometry_msgs/msg/Pose"](position=self.t["geometry_msgs/msg/Point"](x=p.x, y=p.y, z=0.0),
                                               orientation=self.t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w))

    def transform(self, t: float, parent: str, child: str, p: Pose2D) -> Any:
        x, y, z, w = quaternion_of(p.yaw)
        tr = self.t["geometry_msgs/msg/Transform"](translation=self.t["geometry_msgs/msg/Vector3"](x=p.x, y=p.y, z=0.0),
                                                  rotation=self.t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w))
        return self.t["geometry_msgs/msg/TransformStamped"](header=self.header(t, parent), child_frame_id=child,
                                                           transform=tr)

    def serialize(self, msg: Any) -> bytes:
        return bytes(self.store.serialize_ros1(msg, msg.__msgtype__) if self.ros1
                     else self.store.serialize_cdr(msg, msg.__msgtype__))


def record(path: Path, sim: SimTiago, seconds: float, *, start_s: float = 1_700_000_000.0,
           topics: Topics = Topics(), script: Callable[[SimTiago, float], None] | None = None) -> int:
    """Run `sim` for `seconds` and write its topics to `path` (format from the suffix); the message count.

    `script(sim, t)` runs before each 100 Hz step (t in s from the start) to give the robot commands.
    A ROS 2 path names the bag directory's storage file: `run.mcap` → directory `run/` holding it.
    """
    fmt = path.suffix.lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"bag format from the suffix: one of {', '.join('.' + f for f in FORMATS)}, not {path.name!r}")
    ty = _Types(ros1=fmt == "bag")
    writer = _writer(path, fmt)
    names = {"js": ("sensor_msgs/msg/JointState", topics.joint_states), "odom": ("nav_msgs/msg/Odometry", topics.odom),
             "amcl": ("geometry_msgs/msg/PoseWithCovarianceStamped", topics.amcl_pose),
             "tf": ("tf2_msgs/msg/TFMessage", topics.tf)}
    count = 0
    T = ty.t
    with writer:
        conns = {k: writer.add_connection(topic, msgtype, typestore=ty.store) for k, (msgtype, topic) in names.items()}

        def write(key: str, t: float, msg: Any) -> None:
            nonlocal count
            writer.write(conns[key], int(round(t * 1e9)), ty.serialize(msg))
            count += 1
        zeros36 = np.zeros(36)
        for tick in range(int(round(seconds * RATE_HZ))):
            if script is not None:
                script(sim, tick / RATE_HZ)
            sim.step(1.0 / RATE_HZ)
            t = start_s + sim.time
            names_ = list(sim.joints)
            write("js", t, T["sensor_msgs/msg/JointState"](header=ty.header(t, ""), name=names_,
                                                          position=np.array([sim.joints[n] for n in names_]),
                                                          velocity=np.zeros(0), effort=np.zeros(0)))
            if sim.odom_due(tick):
                twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=sim.velocity[0], y=0.0, z=0.0),
                                                     angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=sim.velocity[1]))
                write("odom", t, T["nav_msgs/msg/Odometry"](
                    header=ty.header(t, "odom"), child_frame_id="base_footprint",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=ty.pose(sim.odom_T_base), covariance=zeros36),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=zeros36)))
                write("tf", t, T["tf2_msgs/msg/TFMessage"](
                    transforms=[ty.transform(t, "odom", "base_footprint", sim.odom_T_base)]))
            if sim.amcl_due(tick):
                amcl = sim.amcl_pose()
                write("amcl", t, T["geometry_msgs/msg/PoseWithCovarianceStamped"](
                    header=ty.header(t, "map"),
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=ty.pose(amcl), covariance=zeros36)))
    return count


def _writer(path: Path, fmt: str) -> Any:
    if fmt == "bag":
        from rosbags.rosbag1 import Writer as Writer1

        return Writer1(path)
    from rosbags.rosbag2 import StoragePlugin, Writer as Writer2

    plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
    return Writer2(path.with_suffix(""), version=9, storage_plugin=plugin)
