"""rospy messages from and to the robot link's plain values."""

from __future__ import annotations

from typing import Any, Sequence

import rospy
from geometry_msgs.msg import PoseStamped, TransformStamped
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..pose import quaternion_of
from ..sim import Pose2D


def set_pose(pose: Any, p: Pose2D) -> None:
    """Fill a geometry_msgs/Pose from a planar pose."""
    pose.position.x, pose.position.y, pose.position.z = p.x, p.y, 0.0
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion_of(p.yaw)


def transform(stamp: rospy.Time, parent: str, child: str, p: Pose2D) -> TransformStamped:
    """A TransformStamped parent → child for a planar pose."""
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y = p.x, p.y
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = quaternion_of(p.yaw)
    return t


def joint_trajectory(joint_names: Sequence[str], points: Sequence[dict[str, Any]]) -> JointTrajectory:
    """A JointTrajectory from `{"positions", "time_from_start"}` points (stamp 0: start now)."""
    msg = JointTrajectory()
    msg.joint_names = list(joint_names)
    for p in points:
        pt = JointTrajectoryPoint()
        pt.positions = [float(v) for v in p["positions"]]
        pt.time_from_start = rospy.Duration.from_sec(float(p["time_from_start"]))
        msg.points.append(pt)
    return msg


def trajectory_points(msg: JointTrajectory) -> list[dict[str, Any]]:
    """A JointTrajectory's points as plain values."""
    return [{"positions": list(p.positions), "time_from_start": p.time_from_start.to_sec()} for p in msg.points]


def goal(p: Pose2D, frame: str = "map") -> PoseStamped:
    """A navigation goal in `frame`."""
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = rospy.Time.now(), frame
    set_pose(msg.pose, p)
    return msg
