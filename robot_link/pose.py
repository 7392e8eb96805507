"""The base pose in the home (map) frame: AMCL's map pose, kept current between AMCL updates by odometry."""

from __future__ import annotations

import bisect
import math
from typing import Any

from .sim import Pose2D

ODOM_HISTORY = 512  # odometry poses kept to look up the one at an AMCL stamp (5 s at 100 Hz)


def yaw_of(q: Any) -> float:
    """Yaw (rad) of a quaternion with x, y, z, w attributes."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_of(yaw: float) -> tuple[float, float, float, float]:
    """x, y, z, w of a rotation by yaw about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def stamp_s(stamp: Any) -> float:
    """Seconds of a ROS 1 (secs, nsecs) or ROS 2 (sec, nanosec) time."""
    if hasattr(stamp, "secs"):
        return stamp.secs + stamp.nsecs * 1e-9
    return stamp.sec + stamp.nanosec * 1e-9


def pose2d(pose: Any) -> Pose2D:
    """The planar part of a geometry_msgs/Pose."""
    return Pose2D(pose.position.x, pose.position.y, yaw_of(pose.orientation))


class BaseTracker:
    """map_T_base = map_T_odom ∘ odom_T_base, with map_T_odom re-anchored by every AMCL pose (or map→odom tf)."""

    def __init__(self) -> None:
        self._stamps: list[float] = []
        self._odom: list[Pose2D] = []
        self.map_T_odom: Pose2D | None = None
        self.amcl: Pose2D | None = None
        self.amcl_stamp: float | None = None

    def on_odom(self, stamp: float, odom_T_base: Pose2D) -> None:
        """An odometry pose (odom frame)."""
        if self._stamps and stamp < self._stamps[-1]:
            self._stamps.clear()
            self._odom.clear()  # time went back (a bag restarted, sim time reset): start over
        self._stamps.append(stamp)
        self._odom.append(odom_T_base)
        if self.map_T_odom is None and self.amcl is not None:  # AMCL came first: anchor at this odometry
            self.map_T_odom = self.amcl.compose(odom_T_base.inverse())
        if len(self._stamps) > ODOM_HISTORY:
            del self._stamps[: len(self._stamps) - ODOM_HISTORY]
            del self._odom[: len(self._odom) - ODOM_HISTORY]

    def on_amcl(self, stamp: float, map_T_base: Pose2D) -> None:
        """An AMCL pose (map frame): anchors odometry at the odometry pose of the same instant."""
        self.amcl, self.amcl_stamp = map_T_base, stamp
        odom_then = self._odom_at(stamp)
        self.map_T_odom = map_T_base.compose(odom_then.inverse()) if odom_then is not None else None

    def on_map_odom(self, map_T_odom: Pose2D) -> None:
        """AMCL's map → odom transform from /tf."""
        self.map_T_odom = map_T_odom

    def _odom_at(self, stamp: float) -> Pose2D | None:
        if not self._stamps:
            return None
        i = bisect.bisect_right(self._stamps, stamp)
        return self._odom[max(i - 1, 0)]

    @property
    def map_T_base(self) -> Pose2D | None:
        """The current base pose in the map; AMCL's last pose if no odometry came yet; None before AMCL."""
        if self.map_T_odom is not None and self._odom:
            return self.map_T_odom.compose(self._odom[-1])
        return self.amcl
