"""What a home-scoped query's dataset costs on the on-disk store: Q1-Q4 of bench/kb.py evaluated three ways.

  3 graphs     default graph = the home + the ontology + its inferred edges (what /sparql?home= asks the worker for)
  home only    default graph = the home graph alone (types are materialised, so Q1-Q4 need nothing else)
  memory copy  the three graphs' triples in the default graph of an in-memory store (what world.query(home=) uses)

Each figure is the median of 5 evaluations including pyoxigraph's JSON serialisation of the results, in this
process, on a synthetic home (bench/synthetic.py) in a fresh on-disk world.

    python bench/sparql_dataset.py --objects 10000 --json bench/results/sparql_dataset.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import pyoxigraph as ox

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from kb import HOME, QUERY_NAMES, sparql_texts, timed  # noqa: E402
from semantic_twin import codec  # noqa: E402
from semantic_twin.world import World, with_prefixes  # noqa: E402
from synthetic import synthetic_home  # noqa: E402


def median_ms(run: Callable[[], object], repeat: int = 5) -> float:
    """Median of `repeat` timed runs after one untimed run."""
    run()
    times, _ = timed(run, repeat, float("inf"))
    return 1e3 * statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--objects", type=int, default=10000)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        world = World.open(Path(tmp))
        synthetic_home(world, HOME, args.objects)
        world.close()
        disk = ox.Store.read_only(str(Path(tmp) / "store"))
        graphs = [codec.home_iri(HOME), codec.ONTOLOGY_GRAPH, codec.INFERRED_GRAPH]
        t0 = time.perf_counter()
        memory = ox.Store()
        memory.bulk_extend(ox.Quad(q.subject, q.predicate, q.object)
                           for g in graphs for q in disk.quads_for_pattern(None, None, None, ox.NamedNode(g)))
        copy_s = time.perf_counter() - t0
        json_fmt = ox.QueryResultsFormat.JSON
        rows = []
        for q in QUERY_NAMES:
            text = with_prefixes(sparql_texts(HOME)[q])
            row = {"query": q}
            for name, dataset in (("3 graphs", graphs), ("home only", graphs[:1])):
                nodes = [ox.NamedNode(g) for g in dataset]
                row[name] = median_ms(lambda: disk.query(text, default_graph=nodes, named_graphs=[]).serialize(
                    format=json_fmt))
            row["memory copy"] = median_ms(lambda: memory.query(text).serialize(format=json_fmt))
            rows.append(row)
    print(f"{args.objects} objects; load average {os.getloadavg()[0]:.2f}; memory copy built in {copy_s:.2f} s "
          f"from the on-disk quads\n")
    print("| query | 3 graphs (ms) | home only (ms) | memory copy (ms) |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['query']} | {r['3 graphs']:.2f} | {r['home only']:.2f} | {r['memory copy']:.2f} |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"objects": args.objects, "copy_s": copy_s, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
