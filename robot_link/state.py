"""The robot's state as the twin takes it: `{"time", "joints": {name: value}, "base": {"x", "y", "yaw"}}`,
assembled from ROS messages (live from rospy or decoded from a bag; both have the same fields)."""

from __future__ import annotations

from typing import Any

from .pose import BaseTracker, pose2d, stamp_s, yaw_of
from .sim import Pose2D
from .tiago import Topics

MAP_FRAMES = ("map", "/map")
ODOM_FRAMES = ("odom", "/odom")
PACE_S = 0.1
BASE_FRAMES = ("base_footprint", "/base_footprint", "base_link", "/base_link")


class RobotState:
    """Joints and base pose merged from the robot's topics; `on(topic, msg)` returns whether to send the state.

    Joint states pace the stream: odometry, AMCL and tf update the base pose that the next joint state
    carries (≤ 10 ms later at TIAGo's 100 Hz), and send it themselves only when joint states stopped
    for PACE_S. At 100 Hz joint states + 50 Hz odometry that is 100 states/s, not 150."""

    def __init__(self, topics: Topics = Topics()) -> None:
        self.topics = topics
        self.joints: dict[str, float] = {}
        self.base = BaseTracker()
        self.time: float | None = None
        self._handlers = {topics.joint_states: self._joint_state, topics.odom: self._odom,
                          topics.amcl_pose: self._amcl, topics.tf: self._tf}
        self._odom_from_topic = False
        self._joints_at: float | None = None

    @property
    def topic_names(self) -> tuple[str, ...]:
        """The topics this state reads."""
        return tuple(self._handlers)

    def on(self, topic: str, msg: Any) -> bool:
        """Take one message; True if the joints or the base pose changed."""
        handler = self._handlers.get(topic)
        return handler(msg) if handler is not None else False

    def _stamp(self, t: float) -> None:
        self.time = t if self.time is None else max(self.time, t)

    def _unpaced(self, t: float) -> bool:
        """Whether no joint state came within PACE_S before t (then base updates send themselves)."""
        return self._joints_at is None or t - self._joints_at > PACE_S

    def _joint_state(self, msg: Any) -> bool:
        for name, value in zip(msg.name, msg.position):
            self.joints[name] = float(value)
        self._joints_at = stamp_s(msg.header.stamp)
        self._stamp(self._joints_at)
        return True

    def _odom(self, msg: Any) -> bool:
        self._odom_from_topic = True
        t = stamp_s(msg.header.stamp)
        self.base.on_odom(t, pose2d(msg.pose.pose))
        self._stamp(t)
        return self.base.map_T_base is not None and self._unpaced(t)

    def _amcl(self, msg: Any) -> bool:
        t = stamp_s(msg.header.stamp)
        self.base.on_amcl(t, pose2d(msg.pose.pose))
        self._stamp(t)
        return self._unpaced(t)

    def _tf(self, msg: Any) -> bool:
        changed, t = False, None
        for tr in msg.transforms:
            parent, child = tr.header.frame_id, tr.child_frame_id
            p = Pose2D(tr.transform.translation.x, tr.transform.translation.y, yaw_of(tr.transform.rotation))
            if parent in MAP_FRAMES and child in ODOM_FRAMES:
                self.base.on_map_odom(p)
                changed, t = True, stamp_s(tr.header.stamp)
            elif parent in ODOM_FRAMES and child in BASE_FRAMES and not self._odom_from_topic:
                t = stamp_s(tr.header.stamp)
                self.base.on_odom(t, p)  # tf-only recordings: odometry from odom → base
                changed = True
        return changed and self.base.map_T_base is not None and self._unpaced(t)  # type: ignore[arg-type]

    def message(self) -> dict[str, Any] | None:
        """The state for the twin, or None before the first joint state and base pose."""
        base = self.base.map_T_base
        if self.time is None or base is None or not self.joints:
            return None
        return {"time": self.time, "joints": dict(self.joints), "base": base.as_dict()}
