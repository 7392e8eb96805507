"""API benchmark (issue 4 item 7): concurrent clients against `semantic-twin serve` and `oxigraph serve`.

Homes: the paper lab and a synthetic home of 10k objects (bench/synthetic.py), in an on-disk
embedded store (as `semantic-twin serve --data DIR` runs it). Workloads, each for `--duration`
seconds with `--clients` concurrent keep-alive clients:

  rest-heatable   GET /homes/{home}/objects?affordance=Heatable            (our API)
  sparql-heated   SELECT ?o ?h WHERE { ?o :canBeHeatedBy ?h } via our /sparql, default-graph-uri = the home graph
  oxigraph-heated the same query at oxigraph serve's /query, default-graph-uri = the home graph,
                  on the same triples (the home graphs dumped to N-Quads and `oxigraph load`ed)
  floor-query     the same query evaluated in a bare ASGI app on the same uvicorn (bench/asgi_floor.py):
                  pyoxigraph in the server process, no auth, guard, time limit or worker process
  floor-fixed     that app answering its first result again without evaluating: the HTTP stack alone

Both servers run as separate processes bound to 127.0.0.1; the load generator is one process of
`--clients` threads using http.client (so client overhead is the same for both servers). Every
answer is checked (status 200, same row count as the first answer).

    python bench/api.py --json bench/results/api.json          # 8 clients x 10 s, paper lab + 10k
    python bench/api.py --duration 3 --objects 2000             # quicker
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from processes import free_port, stop, wait_up  # noqa: E402
from semantic_twin.codec import home_iri  # noqa: E402
from semantic_twin.world import World  # noqa: E402

H = "https://w3id.org/semantic-twin/household#"
HEATED = f"PREFIX : <{H}> SELECT ?o ?h WHERE {{ ?o :canBeHeatedBy ?h }}"
ACCEPT_JSON = {"Accept": "application/sparql-results+json"}
# Our clients send the server's token: anonymous clients may have only 4 SPARQL requests in flight
# (api/limits.py), and oxigraph serve has no such bound.
TOKEN = {"Authorization": "Bearer bench"}


def oxigraph_exe() -> str:
    exe = Path(sys.executable).parent / "oxigraph"
    return str(exe) if exe.exists() else "oxigraph"


def build(data: Path, n_objects: int, dump: Path) -> list[str]:
    """The paper lab and a synthetic home in an on-disk world at `data`; the home graphs as N-Quads in `dump`."""
    from synthetic import synthetic_home

    world = World.open(data)
    homes = ["paper_lab"]
    if "paper_lab" not in world.homes():
        world.load_bundled_scene("paper_lab")
    if n_objects > 0:
        big = f"home{n_objects // 1000}k" if n_objects >= 1000 else f"home{n_objects}"
        if big not in world.homes():
            t = time.monotonic()
            synthetic_home(world, big, n_objects)
            print(f"built {big} in {time.monotonic() - t:.1f} s", file=sys.stderr)
        homes.append(big)
    import pyoxigraph as ox

    store = world.store._store  # type: ignore[attr-defined]  # the embedded pyoxigraph Store
    with open(dump, "wb") as f:
        for home in homes:
            f.write(ox.serialize(store.quads_for_pattern(None, None, None, ox.NamedNode(home_iri(home))),
                                 format=ox.RdfFormat.N_QUADS))
    world.close()
    return homes


class Load:
    """`clients` threads, each with one keep-alive connection, sending the same request for `duration` s."""

    def __init__(self, port: int, method: str, path: str, body: bytes | None, headers: dict[str, str]) -> None:
        self.port, self.method, self.path, self.body, self.headers = port, method, path, body, headers

    def once(self, conn: http.client.HTTPConnection) -> tuple[int, bytes]:
        conn.request(self.method, self.path, body=self.body, headers=self.headers)
        r = conn.getresponse()
        return r.status, r.read()

    def run(self, clients: int, duration: float, check: Any) -> dict[str, Any]:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        status, body = self.once(conn)  # warm-up, and the reference answer
        if status != 200:
            raise RuntimeError(f"{self.path}: HTTP {status}: {body[:300]!r}")
        expected = check(body)
        for _ in range(3):
            self.once(conn)
        conn.close()
        latencies: list[list[float]] = [[] for _ in range(clients)]
        errors = [0] * clients
        start = threading.Event()
        stop_at = [0.0]

        def client(i: int) -> None:
            c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
            start.wait()
            while time.perf_counter() < stop_at[0]:
                t = time.perf_counter()
                st, b = self.once(c)
                latencies[i].append(time.perf_counter() - t)
                if st != 200 or check(b) != expected:
                    errors[i] += 1
            c.close()

        threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
        for th in threads:
            th.start()
        t0 = time.perf_counter()
        stop_at[0] = t0 + duration
        start.set()
        for th in threads:
            th.join()
        elapsed = time.perf_counter() - t0
        lat = sorted(x for li in latencies for x in li)
        n = len(lat)
        return {
            "requests": n, "errors": sum(errors), "rows": expected,
            "throughput_rps": n / elapsed,
            "p50_ms": 1e3 * lat[n // 2] if n else None,
            "p99_ms": 1e3 * lat[min(n - 1, int(n * 0.99))] if n else None,
            "mean_ms": 1e3 * statistics.fmean(lat) if n else None,
        }


def rows_json_objects(body: bytes) -> int:
    return len(json.loads(body)["objects"])


def rows_sparql(body: bytes) -> int:
    return len(json.loads(body)["results"]["bindings"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0, help="seconds per workload (default 10)")
    ap.add_argument("--clients", type=int, default=8, help="concurrent clients (default 8)")
    ap.add_argument("--objects", type=int, default=10000, help="size of the synthetic home (0: paper lab only)")
    ap.add_argument("--no-oxigraph", action="store_true", help="skip the oxigraph serve comparison")
    ap.add_argument("--workloads", default="rest-heatable,sparql-heated,oxigraph-heated,floor-query,floor-fixed")
    ap.add_argument("--data", type=Path, default=None, help="reuse/keep the data directory")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args(argv)
    workloads = set(args.workloads.split(","))
    if args.no_oxigraph:
        workloads.discard("oxigraph-heated")

    with tempfile.TemporaryDirectory(prefix="bench-api-") as tmp:
        tmpd = Path(tmp)
        data = args.data or tmpd / "data"
        dump = tmpd / "homes.nq"
        homes = build(data, args.objects, dump)
        procs: list[subprocess.Popen] = []
        try:
            api_port = free_port()
            env = {**os.environ, "SEMANTIC_TWIN_TOKEN": "bench"}
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "semantic_twin.app.cli", "serve", "--data", str(data), "--port", str(api_port)],
                cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            wait_up(api_port, "/health", procs[-1])
            ox_port = None
            if "oxigraph-heated" in workloads:
                oxdir = tmpd / "oxigraph"
                subprocess.run([oxigraph_exe(), "load", "--location", str(oxdir), "--file", str(dump)], check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                ox_port = free_port()
                procs.append(subprocess.Popen(
                    [oxigraph_exe(), "serve", "--location", str(oxdir), "--bind", f"127.0.0.1:{ox_port}"],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
                wait_up(ox_port, "/query?query=ASK%7B%7D", procs[-1])
            floor_ports = {}
            for mode in ("query", "fixed"):
                if f"floor-{mode}" in workloads:
                    floor_ports[mode] = port = free_port()
                    procs.append(subprocess.Popen(
                        [sys.executable, "-m", "uvicorn", "asgi_floor:app", "--port", str(port), "--host", "127.0.0.1",
                         "--log-level", "warning", "--no-access-log", "--http", "h11"],
                        cwd=ROOT / "bench", env={**os.environ, "FLOOR_STORE": str(data / "store"), "FLOOR_MODE": mode},
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
                    wait_up(port, "/?query=ASK%7B%7D", procs[-1])
            results = []
            for home in homes:
                plan = []
                if "rest-heatable" in workloads:
                    plan.append(("rest-heatable", Load(api_port, "GET",
                                 f"/homes/{home}/objects?affordance=Heatable", None, TOKEN), rows_json_objects))
                if "sparql-heated" in workloads:
                    plan.append(("sparql-heated", Load(api_port, "GET", "/sparql?" + urlencode(
                        {"query": HEATED, "default-graph-uri": home_iri(home)}), None, {**ACCEPT_JSON, **TOKEN}),
                        rows_sparql))
                if ox_port is not None:
                    plan.append(("oxigraph-heated", Load(ox_port, "GET", "/query?" + urlencode(
                        {"query": HEATED, "default-graph-uri": home_iri(home)}), None, ACCEPT_JSON), rows_sparql))
                for mode, port in floor_ports.items():
                    plan.append((f"floor-{mode}", Load(port, "GET", "/?" + urlencode(
                        {"query": HEATED, "default-graph-uri": home_iri(home)}), None, ACCEPT_JSON), rows_sparql))
                for name, load, check in plan:
                    r = load.run(args.clients, args.duration, check)
                    r.update(home=home, workload=name, clients=args.clients, duration_s=args.duration)
                    results.append(r)
                    print(f"{home:10s} {name:16s} {r['throughput_rps']:8.1f} req/s  p50 {r['p50_ms']:8.2f} ms  "
                          f"p99 {r['p99_ms']:8.2f} ms  rows {r['rows']}  errors {r['errors']}", file=sys.stderr)
        finally:
            for p in procs:
                stop(p)

    by = {(r["home"], r["workload"]): r for r in results}
    print(f"\n{args.clients} clients x {args.duration:g} s; {os.cpu_count()} CPUs; "
          "load average %.2f %.2f %.2f\n" % os.getloadavg())
    print("| home | workload | rows | req/s | p50 ms | p99 ms | errors |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['home']} | {r['workload']} | {r['rows']} | {r['throughput_rps']:.1f} | {r['p50_ms']:.2f} | "
              f"{r['p99_ms']:.2f} | {r['errors']} |")
    ratios = {}
    for home in homes:
        ours, theirs = by.get((home, "sparql-heated")), by.get((home, "oxigraph-heated"))
        if ours and theirs:
            ratios[home] = ours["throughput_rps"] / theirs["throughput_rps"]
            goal = 0.8 if home == "paper_lab" else 1.0  # issue 10's targets
            print(f"\n/sparql vs oxigraph serve throughput on {home}: {ratios[home]:.2f}x (target >= {goal:g}) — "
                  f"{'met' if ratios[home] >= goal else 'MISSED'}")
            for other in ("rest-heatable", "floor-query", "floor-fixed"):
                r = by.get((home, other))
                if r:  # what a route with less behind it reaches on the same HTTP stack
                    print(f"{other} vs oxigraph serve on {home}: {r['throughput_rps'] / theirs['throughput_rps']:.2f}x")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"bench": "api", "clients": args.clients, "duration_s": args.duration,
                                         "objects": args.objects, "cpus": os.cpu_count(), "results": results,
                                         "sparql_vs_oxigraph": ratios}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
