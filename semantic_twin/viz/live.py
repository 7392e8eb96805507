"""Live Rerun view of a World: object moves, state changes and robot motion streamed as they are committed.

    streamer = LiveStreamer(world, "rerun+http://127.0.0.1:9876/proxy").start()
    ...                       # every committed write is now logged, on the `time` timeline (seconds since start)
    streamer.robot_motion(trajectory, base_pose)   # stream an arm trajectory (send_columns, real time)
    streamer.stop()

Start a viewer first, bound to loopback, e.g. `rerun --bind 127.0.0.1 --port 9876` (native), or
`<rerun_cli>/rerun --serve-web --bind 127.0.0.1 --port 9876 --web-viewer-port 9090` (web).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import TYPE_CHECKING
from pathlib import Path

import numpy as np
import rerun as rr

from ..objects import TwinObject
from . import paths
from .blueprint import twin_blueprint
from .household import is_robot
from .physical import send_ee_path, send_joint_series
from .scene import SceneLog
from .viewer import viewer_address, viewer_listening

if TYPE_CHECKING:
    from kinematics.robot import TiagoModel

    from ..robot_body import RobotBody
    from .robot import RobotView

DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
APP_ID = "semantic_twin_live"


class LiveStreamer:
    """Subscribes to a World's events (`subscribe`) and logs every committed change of one home to a Rerun sink.

    url: a gRPC viewer/proxy URL (must be 127.0.0.1 / localhost unless allow_remote), or None with
    `save` for a file (tests). The robot (the home's Tiago object) is drawn from its meshes at its base
    pose and re-posed when its pose changes. Thread-safe: world listeners may fire from any thread.
    """

    def __init__(self, world, url: str | None = DEFAULT_URL, *, home: str = "paper_lab", save: Path | str | None = None,
                 robot_meshes: bool = True, allow_remote: bool = False, recording_id: str | None = None) -> None:
        if url is not None and not allow_remote and not _is_loopback_url(url):
            raise ValueError(f"refusing non-loopback Rerun URL {url!r} (pass allow_remote=True)")
        self.world = world
        self.home = home
        self.url = url
        self.save_path = Path(save) if save is not None else None
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        self.rec.set_log_time_enabled(False)  # the one timeline is `time`
        self._robot_meshes = robot_meshes
        self._robot: TiagoModel | None = None  # loaded on start
        self._view: RobotView | None = None
        self._q_chain: np.ndarray | None = None
        self._q_full: np.ndarray | None = None  # the robot's live joints (from its state messages), once any came
        self._sub = None
        self._body: RobotBody | None = None  # joint names → the full configuration
        self._lock = threading.Lock()
        self._t0 = 0.0
        self.scene: SceneLog | None = None
        self.events = 0

    # --- lifecycle -----------------------------------------------------------------------------
    def start(self) -> LiveStreamer:
        """Connect, log the current home and the robot, subscribe to the world; returns self."""
        sinks: list[rr.GrpcSink | rr.FileSink] = []
        if self.url is not None:
            sinks.append(rr.GrpcSink(self.url))
        if self.save_path is not None:
            sinks.append(rr.FileSink(str(self.save_path)))
        if not sinks:
            raise ValueError("LiveStreamer needs a url or a save path")
        self.rec.set_sinks(*sinks)
        self.rec.send_blueprint(twin_blueprint())
        self._t0 = time.monotonic()
        with self._lock:
            self._now()
            objects = self.world.objects(self.home)
            self.scene = SceneLog(objects, self.world.home_label(self.home))
            self.scene.on_robot_moved = self._pose_robot
            if self._robot_meshes:
                self._load_robot().log_geometry(self.rec)
            self.scene.log_all(self.rec)
            for o in objects:
                if is_robot(o):
                    self._pose_robot(o)
        self._sub = self.world.subscribe(self.home, notify=self._on_events)
        return self

    def stop(self) -> None:
        """Unsubscribe, flush and close the sinks."""
        if self._sub is not None:
            self._sub.close()
        self.rec.flush()
        self.rec.disconnect()

    def __enter__(self) -> LiveStreamer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- events --------------------------------------------------------------------------------
    def _now(self) -> float:
        t = time.monotonic() - self._t0
        paths.set_time(self.rec, t)
        return t

    def _on_events(self) -> None:
        if self.scene is None or self._sub is None:
            return
        with self._lock:
            for event in self._sub.drain():
                self._now()
                for state in event.robots.values():
                    if self._body is not None:
                        self._q_full = self._body.configuration(state.joints)
                moved = self.scene.apply(self.rec, event.objects)
                robot = next((o for o in self.scene.objects.values() if is_robot(o)), None)
                if event.robots and robot is not None and robot.id not in moved:
                    self._pose_robot(robot)  # the arm moved, the base did not
                if moved or event.robots:
                    self.events += 1

    def _load_robot(self) -> RobotView:
        if self._view is None:
            from kinematics.robot import TiagoModel

            from ..robot_body import RobotBody
            from .robot import RobotView

            self._robot = TiagoModel()
            self._view = RobotView(self._robot)
            self._body = RobotBody(self._robot)
        return self._view

    def _base(self, o: TwinObject):
        from kinematics.robot import world_T_base

        return world_T_base(o.pose.x, o.pose.y, o.pose.yaw)

    def _pose_robot(self, o: TwinObject) -> None:
        if self._view is None or self._robot is None:
            return
        if self._q_full is not None:
            self._view.log_pose(self.rec, self._q_full, self._base(o))
            return
        q = self._q_chain if self._q_chain is not None else self._robot.mid_configuration()
        self._view.log_pose(self.rec, self._view.full_configuration(q), self._base(o))

    def robot_motion(self, trajectory, base_pose=None, *, frame: str = "hand_grasping_frame") -> float:
        """Stream a joint trajectory (kinematics.trajectory.Trajectory) starting now; returns its end time.

        base_pose: a pin.SE3 or kinematics.grasp_poses.BasePose (default: the robot object's pose in the home).
        The frames are sent in one batch (send_columns) with their future timestamps, so the viewer plays
        them in real time when following the live timeline.
        """
        view = self._load_robot()
        with self._lock:
            t = self._now()
            if base_pose is None:
                me = [o for o in self.scene.objects.values() if is_robot(o)] if self.scene else []
                w_T_b = self._base(me[0]) if me else None
                if w_T_b is None:
                    raise ValueError("no robot in the home and no base_pose given")
            else:
                w_T_b = base_pose.world_T_base() if hasattr(base_pose, "world_T_base") else base_pose
            q_full = np.array([view.full_configuration(q) for q in trajectory.positions])
            times = t + np.asarray(trajectory.times, dtype=float)
            view.send_motion(self.rec, times, q_full, w_T_b)
            send_ee_path(self.rec, times, view.frame_positions(q_full, w_T_b, frame))
            send_joint_series(self.rec, times, trajectory.joint_names, trajectory.positions)
            self._q_chain = np.asarray(trajectory.positions[-1], dtype=float)
            self.events += 1
            return float(times[-1])


def _is_loopback_url(url: str) -> bool:
    return (viewer_address(url)[0] or "") in ("127.0.0.1", "localhost", "::1")


def attach_from_args(world, args: argparse.Namespace) -> LiveStreamer | None:
    """Extension hook for `semantic-twin serve --rerun [URL]`: start a LiveStreamer on the served home."""
    url = getattr(args, "rerun", None)
    if not url:
        return None
    if not viewer_listening(url):
        # Without this check the gRPC sink would wait seconds for a viewer before serving starts.
        print(f"semantic-twin serve: warning: no Rerun viewer answers at {url}; not streaming. Start one first, "
              "e.g. `.venv/bin/rerun --bind 127.0.0.1 --port 9876`, then restart serve", file=sys.stderr, flush=True)
        return None
    home = getattr(args, "home", None) or "paper_lab"
    streamer = LiveStreamer(world, url, home=home).start()
    print(f"semantic-twin serve: streaming home {home!r} to Rerun at {url}", flush=True)
    return streamer
