"""Start-up time of `semantic-twin serve --data DIR`: from the process start until /health answers, on a data
directory served once before (ontology classified, paper lab snapshot written), plus the import of the CLI alone.

    python bench/serve_start.py --repeat 3 --json bench/results/serve_start.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from processes import free_port, stop, wait_up  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _start(data: Path) -> float:
    """Seconds from spawning `serve` until /health answers; the server is stopped afterwards."""
    port = free_port()
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "semantic_twin.app.cli", "serve", "--data", str(data),
                             "--port", str(port), "--query-workers", "1"], cwd=ROOT,
                            env={**os.environ, "SEMANTIC_TWIN_TOKEN": "bench"},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_up(port, "/health", proc, timeout=300)
        return time.perf_counter() - t
    finally:
        stop(proc)


def _help() -> float:
    """Seconds for `semantic-twin serve --help`: the CLI's imports and nothing else."""
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "semantic_twin.app.cli", "serve", "--help"], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args(argv)
    data = Path(tempfile.mkdtemp(prefix="st-serve-start-")) / "data"
    try:
        first = _start(data)  # the first start classifies the ontology and loads the lab: not what is measured
        rows = []
        for what, fn in (("serve --help", _help), ("serve until /health", lambda: _start(data))):
            times = [fn() for _ in range(args.repeat)]
            rows.append({"what": what, "median_s": round(statistics.median(times), 2),
                         "runs_s": [round(x, 2) for x in times], "loadavg": os.getloadavg()[0]})
    finally:
        shutil.rmtree(data.parent, ignore_errors=True)
    print(f"first start (empty data directory): {first:.2f} s")
    print(f"{'what':<22} {'median s':>9}  runs s               load")
    for r in rows:
        print(f"{r['what']:<22} {r['median_s']:>9.2f}  {str(r['runs_s']):<20} {r['loadavg']:.2f}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return rows


if __name__ == "__main__":
    main()
