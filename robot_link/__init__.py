"""The robot link: a simulated TIAGo, the ROS 1 bridge to the twin, and bag replay.

An optional extra that the core (`semantic_twin`, `api`, `kinematics`) never imports. Everything here
except `ros1/` (rospy, run under Debian's /usr/bin/python3) and `bag` (the `rosbags` library) is
standard-library Python, so the ROS nodes can import it without the venv's packages.
"""
