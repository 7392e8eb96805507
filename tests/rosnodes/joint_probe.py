"""Test-side rospy script: wait until /joint_states shows JOINT at VALUE (±1e-6), print the last value as JSON."""

import json
import sys
import time

import rospy
from sensor_msgs.msg import JointState

name, target, timeout = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
last = {}


def on_js(m):
    if name in m.name:
        last["value"] = m.position[m.name.index(name)]


rospy.init_node("joint_probe", anonymous=True, disable_signals=True, disable_rosout=True)
rospy.Subscriber("/joint_states", JointState, on_js)
deadline = time.time() + timeout
while time.time() < deadline and abs(last.get("value", float("inf")) - target) > 1e-6:
    time.sleep(0.05)
print(json.dumps(last))
