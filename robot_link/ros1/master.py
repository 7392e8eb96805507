"""Watching the ROS master: wait for it, notice it go away, and re-register by restarting the node."""

from __future__ import annotations

import logging
import os
import sys
import time

import rosgraph
import rospy

log = logging.getLogger("robot_link.ros1")


def master_up(caller_id: str) -> bool:
    """Whether the master at $ROS_MASTER_URI answers."""
    try:
        rosgraph.Master(caller_id).getPid()
        return True
    except Exception:  # noqa: BLE001 - socket errors, XML-RPC faults: all mean "not usable now"
        return False


def wait_for_master(caller_id: str, poll_s: float = 0.2) -> None:
    """Block until the master answers, saying so once in the log."""
    if master_up(caller_id):
        return
    log.warning("ROS master at %s unreachable; waiting for it", rosgraph.get_master_uri())
    while not master_up(caller_id):
        time.sleep(poll_s)
    log.warning("ROS master at %s reachable", rosgraph.get_master_uri())


def restart_when_master_returns(caller_id: str) -> None:
    """The master went away: wait for it and restart this process (rospy cannot re-register in place)."""
    log.warning("ROS master at %s went away; waiting for it to come back", rosgraph.get_master_uri())
    while not master_up(caller_id):
        time.sleep(0.2)
    log.warning("ROS master back; restarting the node to register again")
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, [sys.executable, *sys.orig_argv[1:]])


def start_node(name: str, log_format: str) -> None:
    """Log to stderr in `log_format`, wait for the master, register as `name`."""
    logging.basicConfig(level=logging.INFO, format=log_format)
    wait_for_master(name)
    rospy.init_node(name, anonymous=False, disable_signals=True, disable_rosout=True)
    logging.basicConfig(level=logging.INFO, format=log_format, force=True)  # rospy replaced the handlers
    logging.getLogger("rospy").setLevel(logging.WARNING)  # its per-connection INFO lines drown the bridge's own
