"""State messages that drive TIAGo through a grasp: drive up, reach (a planned trajectory), close the hand, lift.

A stand-in for a real robot's telemetry (tests, benches, demos): every step is a plain state message
`{"time", "joints", "base"}`, exactly what a robot link would send.
"""

from __future__ import annotations

import math
from typing import Any

from kinematics.grasp import plan_grasp
from kinematics.grasp_poses import BasePose, GraspObject

# The Hey5's actuated joints, closed on a cup (radians; limits 6.8, 9.3, 6.3).
HAND_CLOSED = {"hand_index_joint": 5.0, "hand_mrl_joint": 6.0, "hand_thumb_joint": 4.5}
HAND_OPEN = {"hand_index_joint": 0.0, "hand_mrl_joint": 0.0, "hand_thumb_joint": 0.0}
LIFT_M = 0.2


def grasp_messages(world: Any, home: str, target: str, base: BasePose, *, support: str | None = None,
                   t0: float, dt: float = 0.1) -> list[dict[str, Any]]:
    """Messages one `dt` apart from `t0`: base to `base` with the arm at the approach, the approach → grasp
    trajectory, the hand closing, the torso lifting by LIFT_M. ValueError if no grasp can be planned."""
    o = world.get(home, target)
    obj = GraspObject(target, o.pose.x, o.pose.y, o.pose.z, o.pose.yaw, (o.size.x, o.size.y, o.size.z))
    obstacles = []
    if support is not None:
        s = world.get(home, support)
        obstacles.append(GraspObject(support, s.pose.x, s.pose.y, s.pose.z, s.pose.yaw,
                                     (s.size.x, s.size.y, s.size.z)).as_obstacle())
    plan = plan_grasp(world.robot_model, obj, base, obstacles=obstacles)
    if not plan.ok or plan.trajectory is None:
        raise ValueError(f"no grasp of {target} from {base}: {plan.reason}")
    names = plan.trajectory.joint_names
    arm = [dict(zip(names, (float(v) for v in q))) for q in plan.trajectory.positions]
    msgs: list[dict[str, Any]] = [{"base": {"x": base.x, "y": base.y, "yaw": base.yaw}, "joints": arm[0]}]
    msgs += [{"joints": q} for q in arm[1:]]
    msgs.append({"joints": dict(HAND_CLOSED)})
    msgs.append({"joints": {"torso_lift_joint": LIFT_M}})
    for k, m in enumerate(msgs):
        m["time"] = t0 + k * dt
    return msgs


def standing_pose(world: Any, home: str, target: str, robot: str, distance_m: float = 0.75) -> BasePose:
    """A base pose `distance_m` short of the target on the line from the robot's base to it, facing it."""
    o, r = world.get(home, target), world.get(home, robot)
    yaw = math.atan2(o.pose.y - r.pose.y, o.pose.x - r.pose.x)
    return BasePose(o.pose.x - distance_m * math.cos(yaw), o.pose.y - distance_m * math.sin(yaw), yaw)
