"""The live twin's figures: telemetry over the WebSocket, SSE delivery, PUT → GET, durable moves with events, `at=`.

    python bench/live.py --json bench/results/live.json            # all parts (60 s of telemetry)
    python bench/live.py --parts ws --seconds 10                   # one part, shorter

Parts:
  ws     a `semantic-twin serve` process; TIAGo grasps the cup by state messages, then 100 Hz messages with
         every joint (48) stream over one WebSocket for --seconds while the held cup follows the hand, and
         5 SSE subscribers time each event from the message's own timestamp (= send time, same clock);
         beside it: the same change seen by polling GET /objects/cup every 100 ms.
  put    PUT …/state then GET …/state until it shows the new time; beside it: PATCH /objects then GET
         (one keep-alive http.client connection, after 10 untimed round trips; its garbage collector is off
         while it times, as timeit does).
  moves  durable world.move on a 10k-object home (on disk), each appending its event in the same update.
  at     a 10k-object home with 100k events of history: World.at(home, t).objects(affordance=Pickable)
         and .objects() at random times; beside it: the same query on the live twin.
"""

from __future__ import annotations

import argparse
import gc
import http.client
import json
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from processes import free_port, stop, wait_up  # noqa: E402
from synthetic import synthetic_home  # noqa: E402

from semantic_twin.client import TwinClient  # noqa: E402
from semantic_twin.grasp_drive import grasp_messages, standing_pose  # noqa: E402
from semantic_twin.world import World  # noqa: E402

TOKEN = "bench-token"
H = "paper_lab"


def pct(values: list[float], p: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(math.ceil(p / 100 * len(s))) - 1)] if s else math.nan


def row(part: str, metric: str, value: float, unit: str, target: str, replaces: str = "") -> dict[str, Any]:
    return {"part": part, "metric": metric, "value": value, "unit": unit, "target": target, "replaces": replaces}


class Server:
    """`semantic-twin serve` on a fresh data directory, loopback only."""

    def __init__(self, data: Path) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        exe = Path(sys.executable).parent / "semantic-twin"
        self.proc = subprocess.Popen([str(exe), "serve", "--data", str(data), "--port", str(self.port),
                                      "--token", TOKEN], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_up(self.port, "/health", self.proc)

    def stop(self) -> None:
        stop(self.proc, timeout=30)


def full_state(t: float, k: int, hold: dict[str, float], table: Any) -> dict[str, Any]:
    """Every joint of TIAGo: the grasp's arm pose swaying on the shoulder, the hand held closed."""
    joints = {name: spec.default for name, spec in table.specs.items()}
    joints.update(hold)
    joints["arm_1_joint"] = hold["arm_1_joint"] + 0.15 * math.sin(2 * math.pi * 0.2 * k / 100)
    joints["head_1_joint"] = 0.3 * math.sin(2 * math.pi * 0.1 * k / 100)
    return {"time": t, "joints": joints}


def bench_ws(seconds: float, subscribers: int) -> list[dict[str, Any]]:
    from semantic_twin.robot_state import JointTable

    with tempfile.TemporaryDirectory() as tmp:
        server = Server(Path(tmp) / "data")
        try:
            local = World.open(None)
            local.load_bundled_scene(H)
            client = TwinClient(server.url, token=TOKEN)
            msgs = grasp_messages(local, H, "cup", standing_pose(local, H, "cup", "tiago"), support="table2",
                                  t0=time.time())
            for m in msgs:
                client.set_robot_state(H, "tiago", m)
            held = client.robot_state(H, "tiago")
            assert held.held == "cup", "the grasp did not take hold of the cup"
            table = JointTable.of(local.robot_model)
            start_seq = client.events(H, after=0, limit=10_000)[-1].seq
            latencies: list[list[float]] = [[] for _ in range(subscribers)]
            counts = [0] * subscribers
            stop = threading.Event()

            def listen(i: int) -> None:
                with httpx.Client(base_url=server.url, timeout=httpx.Timeout(10, read=30)) as http:
                    with http.stream("GET", f"/homes/{H}/events", params={"after": start_seq},
                                     headers={"Accept": "text/event-stream"}) as r:
                        for line in r.iter_lines():
                            if line.startswith("data:"):
                                e = json.loads(line[5:])
                                sent = e["robots"].get("tiago", {}).get("time")
                                if sent is not None:
                                    latencies[i].append(time.time() - sent)
                                    counts[i] += 1
                            if stop.is_set():
                                return

            threads = [threading.Thread(target=listen, args=(i,), daemon=True) for i in range(subscribers)]
            for t in threads:
                t.start()
            # The stream's times are the wall clock: start once it has passed the grasp's last message (its
            # 29 steps span 2.8 s of robot time; a fast twin takes them sooner, and would refuse the first).
            time.sleep(max(1.0, msgs[-1]["time"] - time.time() + 0.01))
            n = int(seconds * 100)
            t0 = time.time()
            late = 0
            with client.state_stream(H, "tiago") as ws:
                for k in range(n):
                    due = t0 + k / 100
                    now = time.time()
                    if now < due:
                        time.sleep(due - now)
                    elif now - due > 0.01:
                        late += 1
                    ws.send(full_state(time.time(), k, held.joints, table))
                send_s = time.time() - t0
                refused = ws.refusals(timeout=0.5)
            deadline = time.time() + 10
            while min(counts) < n and time.time() < deadline:
                time.sleep(0.05)
            drained_s = time.time() - t0
            stop.set()
            cup = client.get(H, "cup")
            state = client.robot_state(H, "tiago")
            lat = [x * 1000 for per in latencies for x in per[-n:]]
            polled = poll_latency(server.url)
        finally:
            server.stop()
    return [
        row("ws", "messages sent at 100 Hz (48 joints each)", n, "msgs", f"{seconds:.0f} s sustained",
            f"{late} sent >10 ms late; {len(refused)} refused"),
        row("ws", "send rate", n / send_s, "msg/s", "100"),
        row("ws", "events received per subscriber (min)", min(counts), "events", f"= {n}",
            f"all delivered {drained_s - send_s:.2f} s after the last send"),
        row("ws", "cup still held and following", float(state.held == "cup" and cup.state["isPickedUp"]), "bool", "1",
            f"cup at z={cup.pose.z:.3f}"),
        row("ws", f"ingest → SSE p50 ({subscribers} subscribers)", pct(lat, 50), "ms", ""),
        row("ws", f"ingest → SSE p99 ({subscribers} subscribers)", pct(lat, 99), "ms", "≤ 20",
            f"polling GET /objects/cup every 100 ms: p50 {pct(polled, 50):.1f} / p99 {pct(polled, 99):.1f} ms"),
    ]


def poll_latency(url: str, samples: int = 40) -> list[float]:
    """From a PATCH to its first sight by a client polling GET /objects/cup every 100 ms (ms)."""
    out = []
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {TOKEN}"}) as http:
        for k in range(samples):
            x = 1.0 + 0.01 * k
            stop, seen = threading.Event(), []

            def poll() -> None:
                while not stop.is_set():
                    if abs(httpx.get(f"{url}/homes/{H}/objects/apple").json()["pose"]["x"] - x) < 1e-9:
                        seen.append(time.perf_counter())
                        return
                    time.sleep(0.1)

            t = threading.Thread(target=poll)
            time.sleep(random.random() * 0.1)
            t0 = time.perf_counter()
            http.patch(f"/homes/{H}/objects/apple", json={"pose": {"x": x, "y": -3.3, "z": 0.75}})
            t.start()
            t.join(timeout=5)
            stop.set()
            if seen:
                out.append((seen[0] - t0) * 1000)
    return out


class Keepalive:
    """One keep-alive http.client connection with the token: the lightest client, as bench/api.py uses.

    httpx adds ~1 ms of its own per request here (PUT+GET p50 5.1-5.8 against 3.1-3.5 ms, load 2.3), which is
    the client's cost, not the twin's.
    """

    def __init__(self, port: int) -> None:
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)

    def call(self, method: str, path: str, body: Any = None) -> Any:
        headers = {"Authorization": f"Bearer {TOKEN}"}
        data = None
        if body is not None:
            data, headers["Content-Type"] = json.dumps(body), "application/json"
        self.conn.request(method, path, body=data, headers=headers)
        r = self.conn.getresponse()
        answer = r.read()
        if r.status != 200:
            raise RuntimeError(f"{method} {path}: HTTP {r.status}: {answer[:300]!r}")
        return json.loads(answer)


def bench_put(samples: int) -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory() as tmp:
        server = Server(Path(tmp) / "data")
        try:
            put_get, patch_get = [], []
            http = Keepalive(server.port)
            state, objects = f"/homes/{H}/robots/tiago/state", f"/homes/{H}/objects"
            for _ in range(10):  # untimed: the first state message loads the robot model (~1 s)
                http.call("PUT", state, {"joints": {}})
                http.call("GET", objects)
            # This client's own collector is off while it times, as timeit does: its pauses are not the server's.
            gc.disable()
            base = time.time()
            for k in range(samples):
                t = base + k * 0.001
                t0 = time.perf_counter()
                http.call("PUT", state, {"time": t, "joints": {"head_1_joint": 0.001 * (k % 500)}})
                got = http.call("GET", state)
                put_get.append((time.perf_counter() - t0) * 1000)
                assert got["time"] == t
            for k in range(samples):
                t0 = time.perf_counter()
                http.call("PATCH", f"{objects}/tiago",
                          {"pose": {"x": 3.34 + 0.0001 * (k % 100), "y": -1.97, "yaw": -1.5707963267948966}})
                http.call("GET", objects)
                patch_get.append((time.perf_counter() - t0) * 1000)
            gc.enable()
        finally:
            server.stop()
    return [row("put", "PUT …/state → visible in GET, p50", pct(put_get, 50), "ms", ""),
            row("put", "PUT …/state → visible in GET, p99", pct(put_get, 99), "ms", "≤ 10",
                f"PATCH /objects/tiago + GET /objects: p50 {pct(patch_get, 50):.1f} / p99 {pct(patch_get, 99):.1f} ms")]


def bench_moves(n_objects: int, moves: int) -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory() as tmp:
        world = World.open(Path(tmp) / "data")
        synthetic_home(world, "big", n_objects)
        ids = sorted(o.id for o in world.objects("big", affordance="Pickable"))[:200]
        objs = {oid: world.get("big", oid) for oid in ids}
        start = world.events("big")[-1].seq
        t0 = time.perf_counter()
        for k in range(moves):
            o = objs[ids[k % len(ids)]]
            world.move("big", o.id, {"x": o.pose.x + 0.001 * (k % 7), "y": o.pose.y, "z": o.pose.z})
        dt = time.perf_counter() - t0
        stored = len(world.events("big", after=start))
        store_bytes = sum(f.stat().st_size for f in (Path(tmp) / "data" / "store").rglob("*") if f.is_file())
        world.close()
    return [row("moves", f"durable moves with events at {n_objects // 1000}k objects", moves / dt, "moves/s", "≥ 2,000",
                f"{stored} events stored; store {store_bytes / 1e6:.0f} MB after"),
            row("moves", "per move", dt / moves * 1000, "ms", "")]


def bench_at(n_objects: int, n_events: int, queries: int) -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory() as tmp:
        world = World.open(Path(tmp) / "data")
        synthetic_home(world, "big", n_objects)
        ids = sorted(o.id for o in world.objects("big", affordance="Pickable"))
        objs = {oid: world.get("big", oid) for oid in ids}
        rng = random.Random(0)
        t_first = world.events("big")[0].time
        t0 = time.perf_counter()
        for k in range(n_events):
            o = objs[ids[rng.randrange(len(ids))]]
            world.move("big", o.id, {"x": o.pose.x + 0.01 * rng.random(), "y": o.pose.y, "z": o.pose.z})
        build_s = time.perf_counter() - t0
        t_last = world.events("big")[-1].time
        world.close()
        t0 = time.perf_counter()
        world = World.open(Path(tmp) / "data")
        world.events("big")  # load the log and its history index (once per process)
        load_s = time.perf_counter() - t0
        at_ms, all_ms, live_ms = [], [], []
        for _ in range(queries):
            t = rng.uniform(t_first, t_last)
            q0 = time.perf_counter()
            n = len(world.at("big", t).objects("big", affordance="Pickable"))
            at_ms.append((time.perf_counter() - q0) * 1000)
            q0 = time.perf_counter()
            world.at("big", t).objects("big")
            all_ms.append((time.perf_counter() - q0) * 1000)
            q0 = time.perf_counter()
            world.objects("big", affordance="Pickable")
            live_ms.append((time.perf_counter() - q0) * 1000)
        n_stored = len(world.events("big"))
        world.close()
    return [row("at", f"at= objects(affordance=Pickable) ({n} rows), {n_objects // 1000}k objects, "
                      f"{n_stored // 1000}k events, median", statistics.median(at_ms), "ms", "≤ 50",
                f"the same query on the live twin: {statistics.median(live_ms):.2f} ms"),
            row("at", "at= every object (no filter), median", statistics.median(all_ms), "ms", ""),
            row("at", "at= objects(affordance=Pickable) p99", pct(at_ms, 99), "ms", ""),
            row("at", "history loaded at first use (reopened store)", load_s, "s", "",
                f"{n_events} moves written in {build_s:.0f} s")]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--parts", default="ws,put,moves,at")
    parser.add_argument("--seconds", type=float, default=60.0, help="telemetry duration for `ws`")
    parser.add_argument("--subscribers", type=int, default=5)
    parser.add_argument("--objects", type=int, default=10_000)
    parser.add_argument("--events", type=int, default=100_000, help="history length for `at`")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows: list[dict[str, Any]] = []
    runs = {"ws": lambda: bench_ws(args.seconds, args.subscribers), "put": lambda: bench_put(500),
            "moves": lambda: bench_moves(args.objects, 2000), "at": lambda: bench_at(args.objects, args.events, 50)}
    print("| part | metric | value | unit | target | beside it |\n|---|---|---|---|---|---|", flush=True)
    for part in args.parts.split(","):
        for r in runs[part]():  # each part's rows as soon as it is done
            rows.append(r)
            v = r["value"]
            shown = f"{v:,.0f}" if abs(v) >= 100 else f"{v:.2f}"
            print(f"| {r['part']} | {r['metric']} | {shown} | {r['unit']} | {r['target']} | {r['replaces']} |",
                  flush=True)
        if args.json is not None:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({"argv": sys.argv, "cpu_count": os.cpu_count(),
                                             "load_average": os.getloadavg(), "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
