"""Robot-link benchmark (issue 12 item 8): the simulated TIAGo on a real rosmaster through the bridge into
`semantic-twin serve`, and bag replay.

  live   the sim-robot node publishes /joint_states at 100 Hz and odometry at 50 Hz; the ros1-bridge
         streams into the twin; this process follows the twin's event stream (SSE) and takes, for every
         robot state event, receipt time − the state's ROS stamp (publish → visible in the twin), and the
         CPU time of the bridge and the twin processes over the window (/proc/<pid>/stat)
  replay a 60 s, 100 Hz bag of the simulated robot (ROS 1 .bag written with rosbags) replayed with
         --max-rate into the twin (over the state WebSocket in batches, as `semantic-twin replay-bag`
         does): every state, and at the twin's history rate (--hz 10: the twin stores 10 samples/s of a robot's state anyway)

Every process binds 127.0.0.1. Targets: p99 ≤ 20 ms, bridge + twin CPU ≤ 30 % of one core, replay ≥ 20×.

    python bench/robot_link.py --json bench/results/robot_link.json
    python bench/robot_link.py --duration 5 --bag-s 20          # quicker
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.append(str(ROOT / "bench"))  # after ROOT: this script shares its name with the robot_link package

from processes import free_port, stop, wait_up  # noqa: E402
from robot_link.bag import replay_to  # noqa: E402
from robot_link.launch import node_command, ros_env, ros_missing  # noqa: E402
from robot_link.record import record  # noqa: E402
from robot_link.sim import Pose2D, SimTiago  # noqa: E402
from robot_link.tiago import ARM_JOINTS, tiago_urdf, urdf_limits  # noqa: E402
from robot_link.twin import TwinLink  # noqa: E402

TOKEN = "bench-token"
HOME = "paper_lab"
TICK_S = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK_S


def start_twin(tmp: Path) -> tuple[subprocess.Popen, int]:
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's code, whatever the venv has installed
    proc = subprocess.Popen([sys.executable, "-m", "semantic_twin.app.cli", "serve", "--data", str(tmp / "data"),
                             "--port", str(port), "--token", TOKEN],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_up(port, f"/homes/{HOME}/robots/tiago/state", proc)
    return proc, port


class EventFollower(threading.Thread):
    """Follows the twin's SSE stream; records receipt − stamp for each robot state event."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.latencies: list[float] = []
        self.recording = False
        self.stop = False

    def run(self) -> None:
        self.conn = conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        conn.request("GET", f"/homes/{HOME}/events", headers={"Accept": "text/event-stream"})
        resp = conn.getresponse()
        while not self.stop:
            line = resp.fp.readline()
            if not line:
                return
            if not line.startswith(b"data:"):
                continue
            now = time.time()
            state = json.loads(line[5:]).get("robots", {}).get("tiago")
            if state is not None and self.recording:
                self.latencies.append(now - float(state["time"]))


def percentile(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, int(round(q * len(s))) - 1))]


def bench_live(tmp: Path, duration_s: float) -> dict[str, Any]:
    why = ros_missing()
    if why is not None:
        raise SystemExit(f"ROS 1 is missing: {why}")
    twin, port = start_twin(tmp)
    master_port = free_port()
    env = ros_env({k: v for k, v in os.environ.items() if not k.startswith("ROS_")})
    env.update(ROS_MASTER_URI=f"http://127.0.0.1:{master_port}", ROS_IP="127.0.0.1", ROS_LOG_DIR=str(tmp / "roslog"))
    master = subprocess.Popen(["rosmaster", "--core", "-p", str(master_port)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [master]
    try:
        time.sleep(1.0)
        sim = subprocess.Popen(node_command("sim_node", ["--urdf", str(tiago_urdf()), "--x", "3.3", "--y", "-2.4"]),
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        bridge = subprocess.Popen(node_command("bridge_node", ["--twin", f"http://127.0.0.1:{port}", "--token", TOKEN,
                                                               "--home", HOME]),
                                  env=env, stdout=(tmp / "bridge.log").open("w"), stderr=subprocess.STDOUT)
        procs += [sim, bridge]
        follower = EventFollower(port)
        follower.start()
        time.sleep(5.0)  # nodes registered, streams flowing
        # keep the arm moving so that every state changes something
        link = TwinLink(f"http://127.0.0.1:{port}", TOKEN, HOME, "tiago")
        for i in range(int(duration_s / 2) + 1):
            link._request("POST", "/commands", {"kind": "arm_trajectory", "trajectory": {
                "joint_names": list(ARM_JOINTS[:1]),
                "points": [{"positions": [0.5 + (i % 2)], "time_from_start": 2.0 * (i + 1)}]}})
        c0 = {"bridge": cpu_s(bridge.pid), "twin": cpu_s(twin.pid)}
        t0 = time.monotonic()
        follower.recording = True
        time.sleep(duration_s)
        follower.recording = False
        wall = time.monotonic() - t0
        cpu = {k: (cpu_s(p.pid) - c0[k]) / wall * 100 for k, p in (("bridge", bridge), ("twin", twin))}
        follower.stop = True
        follower.conn.sock.shutdown(socket.SHUT_RDWR)
        lat = follower.latencies
        if not lat:
            raise SystemExit(f"no robot state events came through; bridge log:\n{(tmp / 'bridge.log').read_text()[-2000:]}")
        return {"duration_s": wall, "states": len(lat), "states_per_s": len(lat) / wall,
                "latency_ms": {"p50": percentile(lat, 0.5) * 1e3, "p95": percentile(lat, 0.95) * 1e3,
                               "p99": percentile(lat, 0.99) * 1e3, "max": max(lat) * 1e3},
                "cpu_percent": {**cpu, "bridge+twin": cpu["bridge"] + cpu["twin"]}}
    finally:
        for p in [*reversed(procs), twin]:
            stop(p)


def bench_replay(tmp: Path, bag_s: float) -> dict[str, Any]:
    sim = SimTiago.at(urdf_limits(tiago_urdf()), Pose2D(3.3, -2.4, 0.0))

    def script(s: SimTiago, t: float) -> None:
        if abs(t % 4.0) < 1e-9:
            s.follow(ARM_JOINTS[:1], [{"positions": [0.5 + int(t / 4) % 2], "time_from_start": 3.0}])
    bag = tmp / "run.bag"
    t0 = time.perf_counter()
    n = record(bag, sim, bag_s, start_s=time.time() - bag_s - 10, script=script)
    write_s = time.perf_counter() - t0
    out: dict[str, Any] = {"bag_s": bag_s, "messages": n, "bag_mb": bag.stat().st_size / 1e6, "write_s": write_s}
    for name, hz in (("every_state", None), ("history_rate_10hz", 10.0)):
        sub = tmp / f"replay-{name}"
        sub.mkdir()
        twin, port = start_twin(sub)
        try:
            link = TwinLink(f"http://127.0.0.1:{port}", TOKEN, HOME, "tiago")
            stats = replay_to(link, bag, rate=None, max_hz=hz)
        finally:
            stop(twin)
        out[name] = {"states": stats.states, "wall_s": stats.wall_s, "speedup": stats.speedup}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=10.0, help="live measurement window (s)")
    parser.add_argument("--bag-s", type=float, default=60.0, help="length of the replayed bag (s)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-robot-link-") as d:
        tmp = Path(d)
        live = bench_live(tmp, args.duration)
        rep = bench_replay(tmp, args.bag_s)
    lat, cpu = live["latency_ms"], live["cpu_percent"]
    print(f"Robot link bench: sim-robot (100 Hz joint states + 50 Hz odometry) → rosmaster → ros1-bridge → "
          f"semantic-twin serve, {live['duration_s']:.1f} s; replay of a {rep['bag_s']:.0f} s bag")
    print(f"{'measure':<46} {'value':>10}  target")
    print(f"{'-' * 46} {'-' * 10}  ------")
    rows = [("states visible in the twin (per s)", f"{live['states_per_s']:.1f}", ""),
            ("publish → visible p50 (ms)", f"{lat['p50']:.2f}", ""),
            ("publish → visible p95 (ms)", f"{lat['p95']:.2f}", ""),
            ("publish → visible p99 (ms)", f"{lat['p99']:.2f}", f"≤ 20: {'PASS' if lat['p99'] <= 20 else 'FAIL'}"),
            ("publish → visible max (ms)", f"{lat['max']:.2f}", ""),
            ("CPU bridge (% of one core)", f"{cpu['bridge']:.1f}", ""),
            ("CPU twin (% of one core)", f"{cpu['twin']:.1f}", ""),
            ("CPU bridge + twin (% of one core)", f"{cpu['bridge+twin']:.1f}",
             f"≤ 30: {'PASS' if cpu['bridge+twin'] <= 30 else 'FAIL'}"),
            (f"bag: {rep['messages']} messages, {rep['bag_mb']:.1f} MB, written (s)", f"{rep['write_s']:.2f}", ""),
            (f"replay --max-rate: {rep['every_state']['states']} states (s)", f"{rep['every_state']['wall_s']:.2f}", ""),
            ("replay --max-rate speed (× real time)", f"{rep['every_state']['speedup']:.1f}",
             f"≥ 20: {'PASS' if rep['every_state']['speedup'] >= 20 else 'FAIL'}"),
            (f"replay --max-rate --hz 10: {rep['history_rate_10hz']['states']} states (s)",
             f"{rep['history_rate_10hz']['wall_s']:.2f}", ""),
            ("replay --max-rate --hz 10 speed (× real time)", f"{rep['history_rate_10hz']['speedup']:.1f}",
             f"≥ 20: {'PASS' if rep['history_rate_10hz']['speedup'] >= 20 else 'FAIL'}")]
    for name, value, target in rows:
        print(f"{name:<46} {value:>10}  {target}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"live": live, "replay": rep}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
