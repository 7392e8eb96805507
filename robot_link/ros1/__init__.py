"""ROS 1 nodes (rospy, under Debian's /usr/bin/python3): the simulated TIAGo and the bridge to the twin."""
