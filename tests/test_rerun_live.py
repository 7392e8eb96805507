"""LiveStreamer: world writes (moves, state changes) and robot motion logged as they are committed."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rerun.chunk import RrdReader
from servers import free_port, stop
from test_rerun_view import rows

from semantic_twin.viz.live import LiveStreamer
from semantic_twin.world import World


@pytest.fixture()
def small_home():
    world = World.open(None)
    world.create_home("flat")
    world.add("flat", id="table", cls="DiningTable", pose={"x": 1.0, "y": 0.0}, size={"x": 1.0, "y": 0.6, "z": 0.75})
    world.add("flat", id="microwave", cls="Microwave", pose={"x": 1.0, "y": 0.0, "z": 0.75},
              size={"x": 0.35, "y": 0.45, "z": 0.3}, state={"isOpen": False, "isToggledOn": False})
    world.add("flat", id="cup", cls="Cup", pose={"x": 2.5, "y": 0.0}, size={"x": 0.08, "y": 0.08, "z": 0.1})
    world.add("flat", id="tiago", cls="Tiago", pose={"x": 0.0, "y": 0.0, "yaw": 0.0},
              size={"x": 0.54, "y": 0.54, "z": 1.1})
    yield world
    world.close()


def test_changes_are_streamed_at_the_time_they_happen(small_home, tmp_path):
    from kinematics.robot import TiagoModel
    from kinematics.trajectory import quintic_trajectory

    out = tmp_path / "live.rrd"
    streamer = LiveStreamer(small_home, None, home="flat", save=out).start()
    small_home.update("flat", "microwave", state={"isOpen": True})
    small_home.move("flat", "cup", {"x": 1.2, "y": 0.1, "z": 0.75})
    small_home.move("flat", "tiago", {"x": 0.3, "y": 0.0, "yaw": 0.5})
    robot = TiagoModel()
    traj = quintic_trajectory(robot, robot.mid_configuration(), robot.mid_configuration() + 0.2, rate_hz=50.0)
    end = streamer.robot_motion(traj)
    small_home.update("flat", "microwave", state={"isToggledOn": True})
    streamer.stop()
    assert streamer.events == 5

    reader = RrdReader(str(out))
    entities = set(reader.store().schema().entity_paths())
    assert {"/geometric/objects/cup", "/semantic/labels/cup", "/geometric/robot/arm_4_link",
            "/physical/ee_path", "/semantic/map"} <= entities
    micro = [(t, json.loads(v[0])) for t, v in rows(reader, "/semantic/labels/microwave", "state")]
    # (it is re-logged too when its derived relations change, e.g. the cup now near it)
    states = [(s["isOpen"], s["isToggledOn"]) for _, s in micro]
    assert list(dict.fromkeys(states)) == [(False, False), (True, False), (True, True)]
    times = [t for t, _ in micro]
    assert times == sorted(times) and times[0] < times[-1]  # wall-clock order on the one timeline
    toggled = min(t for t, s in micro if s["isToggledOn"])
    assert toggled >= end - traj.times[-1]  # logged after the motion was sent
    cup = rows(reader, "/geometric/objects/cup", "Transform3D:translation")
    assert np.allclose(np.ravel(cup[-1][1])[:2], [1.2, 0.1])
    on_top = rows(reader, "/semantic/relations/on_top_of", "Arrows3D:labels")
    assert "cup onTopOf table" in on_top[-1][1] and "microwave onTopOf table" in on_top[-1][1]
    # the robot: re-posed when its object moved, then the trajectory's frames
    base = rows(reader, "/geometric/robot/base_link", "Transform3D:translation")
    assert np.allclose(np.ravel(base[0][1])[:2], [0.0, 0.0]) and np.allclose(np.ravel(base[-1][1])[:2], [0.3, 0.0])
    ee = rows(reader, "/physical/ee_path", "Points3D:positions")
    assert len(ee) == len(traj) and ee[-1][0] == pytest.approx(end, abs=1e-6)


def test_refuses_a_non_loopback_viewer(small_home):
    with pytest.raises(ValueError, match="loopback"):
        LiveStreamer(small_home, "rerun+http://10.0.0.5:9876/proxy", home="flat")
    LiveStreamer(small_home, "rerun+http://127.0.0.1:9876/proxy", home="flat")  # accepted, not started


def test_serve_rerun_streams_a_rest_move_to_a_headless_viewer(tmp_path):
    """`semantic-twin serve --rerun URL` against a real headless viewer (127.0.0.1): PATCH /objects/cup moves
    the cup's box in the viewer's copy of the live recording (read back with ViewerClient)."""
    import os
    import shutil
    import subprocess
    import sys
    import time
    import urllib.request
    from pathlib import Path

    pytest.importorskip("rerun_cli")
    from semantic_twin.viz.viewer import start_headless_viewer

    cli = shutil.which("semantic-twin", path=str(Path(sys.executable).parent))
    if cli is None:
        pytest.skip("semantic-twin console script not installed")
    rr_port, api_port = free_port(), free_port()
    url = f"rerun+http://127.0.0.1:{rr_port}/proxy"
    env = dict(os.environ, RERUN_ANALYTICS="0", SEMANTIC_TWIN_TOKEN="t")
    viewer, client = start_headless_viewer(rr_port)
    serve = None
    try:
        if client is None:
            pytest.skip("the headless Rerun viewer did not come up (no CPU Vulkan?)")
        serve = subprocess.Popen([cli, "serve", "--data", str(tmp_path / "data"), "--port", str(api_port),
                                  "--rerun", url], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
        base = f"http://127.0.0.1:{api_port}"
        for _ in range(300):
            try:
                urllib.request.urlopen(f"{base}/objects/cup", timeout=1).read()
                break
            except Exception:
                assert serve.poll() is None, serve.stdout.read()
                time.sleep(0.1)
        req = urllib.request.Request(f"{base}/objects/cup", method="PATCH",
                                     data=json.dumps({"pose": {"x": 3.0, "y": -3.3, "z": 0.75, "yaw": 0.0}}).encode(),
                                     headers={"Authorization": "Bearer t", "Content-Type": "application/json"})
        assert json.loads(urllib.request.urlopen(req, timeout=10).read())["pose"]["x"] == 3.0

        def cup_in_viewer():
            state = client.get_state()
            live = [r for r in state.recordings if "semantic_twin_live" in r.store_id]
            if not live:
                return None
            client.set_time("time", duration=live[0].timelines[0].end / 1e9, play_state="paused")
            graph = client.get_transform_graph(store_id=live[0].store_id, include_transforms=True,
                                               frame_filter="entity_path")
            edge = next((e for e in graph["edges"] if e["child"] == "tf#/geometric/objects/cup"), None)
            return None if edge is None else [row[3] for row in edge["source"]["parent_from_child"][:3]]

        got = None
        for _ in range(50):
            try:
                got = cup_in_viewer()
            except Exception as exc:  # noqa: BLE001  # any way the viewer goes away is the machine's, not the twin's
                pytest.skip(f"the headless Rerun viewer stopped answering ({type(exc).__name__}: {exc})")
            if got is not None and abs(got[0] - 3.0) < 1e-4:
                break
            if viewer.poll() is not None:
                pytest.skip(f"the headless Rerun viewer exited (status {viewer.returncode})")
            time.sleep(0.2)
        assert got is not None and np.allclose(got, [3.0, -3.3, 0.75 + 0.05], atol=1e-4), got
    finally:
        if serve is not None:
            stop(serve)
        stop(viewer)


def test_robot_state_messages_move_the_arm_in_the_live_view(small_home, tmp_path):
    out = tmp_path / "arm.rrd"
    streamer = LiveStreamer(small_home, None, home="flat", save=out).start()
    for k in range(3):
        small_home.set_robot_state("flat", "tiago", {"joints": {"arm_1_joint": 0.5 * k, "torso_lift_joint": 0.1 * k}})
    streamer.stop()
    assert streamer.events == 3
    reader = RrdReader(str(out))
    hand = [np.ravel(v)[:3] for _, v in rows(reader, "/geometric/robot/arm_6_link", "Transform3D:translation")]
    assert len(hand) >= 3  # at start, then as the messages come
    final = small_home.robot_state("flat", "tiago")
    assert final.joints["torso_lift_joint"] == pytest.approx(0.2)
    assert hand[-1][2] - hand[-2][2] > 0.09  # the torso lifted the arm
    assert np.linalg.norm(hand[-1][:2] - hand[-2][:2]) > 0.05  # the shoulder turned it
