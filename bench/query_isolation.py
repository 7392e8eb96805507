"""Query isolation (issue 9 item 2): worker processes vs threads for SPARQL on the embedded store on disk.

For each runner, over the paper lab in an on-disk store (as `serve` runs it):

  ask_ms          median latency of 50 small SELECTs (home = paper_lab), idle server
  qps_8           small SELECTs answered per second with 8 in flight at once, for 3 s
  recover_s       4 runaway COUNT(*) two-pattern cross joins sent at once (limit `--timeout`); then a small query is
                  sent every 50 ms: seconds from the runaways' 503s until the first 200
  rss_before_mb   resident memory of the server and its workers before 8 concurrent cross joins
  rss_after_mb    the same, 2 s after they ended

    python -P bench/query_isolation.py --json bench/results/query_isolation.json   # -P: bench/api.py would shadow api/
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path

from api.query_runner import ProcessRunner, QueryJob, ThreadRunner
from semantic_twin.world import PREFIXES, World

SMALL = QueryJob(PREFIXES + "SELECT ?o WHERE { ?o a :Cup }", None, None, None)
RUNAWAY = QueryJob("SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f }", None, None, None)


def _rss_mb(pids: list[int]) -> float:
    total = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/statm") as f:
                total += int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except OSError:
            pass
    return total / 2**20


def _pids(runner: object) -> list[int]:
    pids = [os.getpid()]
    pids += getattr(runner, "worker_pids", [])  # the process runner's workers
    return pids


def _until_ok(run) -> None:  # type: ignore[no-untyped-def]
    while True:
        try:
            run(SMALL)
            return
        except Exception:  # noqa: BLE001 - 503 while the runaways (or a worker start) still hold the endpoint
            time.sleep(0.05)


def measure(kind: str, world: World, timeout_s: float) -> dict[str, float | str]:
    runner = (ProcessRunner(world, Path(world.store.path), timeout_s=timeout_s, workers=2) if kind == "process"
              else ThreadRunner(world, timeout_s=timeout_s, max_abandoned=2))
    loop = asyncio.new_event_loop()
    run = lambda job: loop.run_until_complete(runner.run(job))  # noqa: E731
    for _ in range(2):  # both workers started (a spawned worker takes its first query after its start-up)
        _until_ok(run)
    lat = []
    for _ in range(50):
        t = time.perf_counter()
        run(SMALL)
        lat.append((time.perf_counter() - t) * 1e3)

    async def concurrent(clients: int, seconds: float) -> float:
        done, stop_at = [0], time.monotonic() + seconds

        async def client() -> None:
            while time.monotonic() < stop_at:
                await runner.run(SMALL)
                done[0] += 1

        t0 = time.monotonic()
        await asyncio.gather(*(client() for _ in range(clients)))
        return done[0] / (time.monotonic() - t0)

    qps = loop.run_until_complete(concurrent(8, 3.0))

    async def burst(n: int) -> list[str]:
        out = await asyncio.gather(*(runner.run(RUNAWAY) for _ in range(n)), return_exceptions=True)
        return [type(r).__name__ for r in out]

    loop.run_until_complete(burst(4))
    t = time.monotonic()
    _until_ok(run)
    recover = time.monotonic() - t
    before = _rss_mb(_pids(runner))
    loop.run_until_complete(burst(8))
    t = time.monotonic()
    while getattr(runner, "abandoned", 0) and time.monotonic() - t < 120:
        time.sleep(0.1)
    time.sleep(2.0)
    after = _rss_mb(_pids(runner))
    runner.close()
    loop.close()
    return {"runner": kind, "ask_ms": round(statistics.median(lat), 2), "qps_8": round(qps), "recover_s": round(recover, 2),
            "rss_before_mb": round(before), "rss_after_mb": round(after)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--timeout", type=float, default=2.0, help="query time limit (s)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        world = World.open(Path(tmp))
        world.load_bundled_scene("paper_lab")
        rows = [measure(kind, world, args.timeout) for kind in ("process", "thread")]
        world.close()
    print(f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'runner':8} {'ask_ms':>7} {'qps_8':>6} {'recover_s':>10} {'rss_before_mb':>14} {'rss_after_mb':>13}")
    for r in rows:
        print(f"{r['runner']:8} {r['ask_ms']:>7} {r['qps_8']:>6} {r['recover_s']:>10} {r['rss_before_mb']:>14} "
              f"{r['rss_after_mb']:>13}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"timeout_s": args.timeout, "rows": rows}, indent=2))


if __name__ == "__main__":
    threading.excepthook = lambda a: None  # abandoned thread evaluations may fail late; not part of the figure
    main()
