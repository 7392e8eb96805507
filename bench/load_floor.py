"""Loading a home against the floor set by its store: `synthetic_home` beside pyoxigraph's bulk load of the same triples.

The whole load (validation, derivation, type closure, the store write) is timed; then the home graph it
wrote is read back, serialised as N-Triples and bulk-loaded, untouched, into a fresh on-disk pyoxigraph
store: what no loader of this triple count can beat on this machine with this engine.

    python bench/load_floor.py --objects 100000 --json bench/results/load_floor.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import pyoxigraph as ox

sys.path.insert(0, str(Path(__file__).resolve().parent))
from synthetic import synthetic_home  # noqa: E402

from semantic_twin.codec import home_iri  # noqa: E402
from semantic_twin.world import World  # noqa: E402


def _timed(fn) -> tuple[float, float]:  # noqa: ANN001
    """(wall s, CPU s of this process: every thread, the store's too) of one call."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", type=int, default=100000)
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args(argv)
    load_avg = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="st-load-") as tmp:
        world = World.open(Path(tmp) / "data")
        world.ontology.closure("Cup")  # the ontology is loaded before the clock starts
        wall, cpu = _timed(lambda: synthetic_home(world, "big", args.objects))
        triples = world.store.triples(home_iri("big"))
        world.close()
        dump = ox.serialize(triples, format=ox.RdfFormat.N_TRIPLES)
        quads = len(triples)
        floor = ox.Store(str(Path(tmp) / "floor"))
        f_wall, f_cpu = _timed(lambda: floor.bulk_load(dump, format=ox.RdfFormat.N_TRIPLES,
                                                       to_graph=ox.NamedNode(home_iri("big"))))
        floor.flush()
    rows = [
        {"measure": f"synthetic_home({args.objects}) (s)", "wall_s": wall, "cpu_s": cpu},
        {"measure": f"pyoxigraph bulk_load of its {quads} home triples (s)", "wall_s": f_wall, "cpu_s": f_cpu},
        {"measure": "store floor / whole load", "wall_s": f_wall / wall, "cpu_s": f_cpu / cpu},
    ]
    print(f"load average at start: {load_avg:.2f}")
    print(f"{'measure':<50} {'wall':>9} {'CPU':>9}")
    for r in rows:
        print(f"{r['measure']:<50} {r['wall_s']:>9.2f} {r['cpu_s']:>9.2f}")
    if args.json:
        args.json.write_text(json.dumps({"load_average": load_avg, "objects": args.objects, "quads": quads,
                                         "rows": rows}, indent=2))
    return rows


if __name__ == "__main__":
    main()
