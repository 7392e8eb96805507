"""Test-side rospy script: command the simulated TIAGo (arm, hand, base goal) and report what it published."""

import json
import math
import sys
import time

import rospy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

seen = {"joint_states": 0, "odom": 0, "amcl": 0, "tf_frames": set()}
last = {}


def on_js(m):
    seen["joint_states"] += 1
    last["joints"] = dict(zip(m.name, m.position))
    last["js_stamp"] = m.header.stamp.to_sec()


def on_amcl(m):
    seen["amcl"] += 1
    p = m.pose.pose
    last["amcl"] = [p.position.x, p.position.y, 2 * math.atan2(p.orientation.z, p.orientation.w), m.header.frame_id]


def on_odom(m):
    seen["odom"] += 1


def on_tf(m):
    for t in m.transforms:
        seen["tf_frames"].add(f"{t.header.frame_id}->{t.child_frame_id}")


rospy.init_node("drive_sim", disable_signals=True, disable_rosout=True)
rospy.Subscriber("/joint_states", JointState, on_js)
rospy.Subscriber("/amcl_pose", PoseWithCovarianceStamped, on_amcl)
rospy.Subscriber("/mobile_base_controller/odom", Odometry, on_odom)
rospy.Subscriber("/tf", TFMessage, on_tf)
arm = rospy.Publisher("/arm_controller/command", JointTrajectory, queue_size=1, latch=True)
hand = rospy.Publisher("/hand_controller/command", JointTrajectory, queue_size=1, latch=True)
goal = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
deadline = time.time() + 20
while "joints" not in last and time.time() < deadline:
    time.sleep(0.05)
t0 = time.time()
traj = JointTrajectory(joint_names=[f"arm_{i}_joint" for i in range(1, 8)])
traj.points = [JointTrajectoryPoint(positions=[1.0, 0.5, -1.0, 1.0, 0.0, 0.0, 9.0],  # arm_7 beyond its limit
                                    time_from_start=rospy.Duration(1.0))]
arm.publish(traj)
hand.publish(JointTrajectory(joint_names=["hand_thumb_joint", "hand_index_joint", "hand_mrl_joint"],
                             points=[JointTrajectoryPoint(positions=[2.0, 2.0, 3.0], time_from_start=rospy.Duration(1.0))]))
g = PoseStamped()
g.header.frame_id = "map"
g.pose.position.x, g.pose.position.y = float(sys.argv[1]), float(sys.argv[2])
g.pose.orientation.z, g.pose.orientation.w = math.sin(0.25), math.cos(0.25)
goal.publish(g)
time.sleep(float(sys.argv[3]))
print(json.dumps({"seen": {k: (sorted(v) if isinstance(v, set) else v) for k, v in seen.items()},
                  "joints": last["joints"], "amcl": last.get("amcl"), "elapsed": time.time() - t0}))
