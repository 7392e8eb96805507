"""Knowledge-base benchmark (issue 2 item 7): our World on its on-disk store vs owlready2 and rdflib.

Synthetic homes (bench/synthetic.py) of 1k, 10k and 100k objects; four query kinds and a durable
move-one-object update, on the same triples in every engine:

  Q1  pickable objects and the heating appliances that can heat them
  Q2  closed openable receptacles and their contents
  Q3  fillable pickable objects on a table
  Q4  (selective) heating appliances that are receptacles, in the room of one given object

Engines: `kb` (World API on `World.open(dir)`), `kb-sparql` (the same world's `world.query`),
`kb-http` (the same store behind `semantic-twin serve`: GET /sparql?home=, JSON results read by the client),
`owlready2` (its native SPARQL on a SQLite file holding an export of our home + ontology graphs)
and `rdflib` (in-memory Graph, small sizes only). Every engine must return the same rows.

    python bench/kb.py --sizes 1000,10000 --json bench/results/kb.json
    python bench/kb.py                      # 1k, 10k, 100k
    python bench/kb.py --sizes 1000,10000 --move-only   # world.move alone, 3 runs per size
"""

from __future__ import annotations

import argparse
import gc
import http.client
import io
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

import pyoxigraph as ox

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from semantic_twin.codec import ONTOLOGY_GRAPH, XSD_DOUBLE, home_iri, object_iri  # noqa: E402
from semantic_twin.ontology import H, Ontology  # noqa: E402
from semantic_twin.world import World  # noqa: E402
from processes import free_port, stop, wait_up  # noqa: E402
from synthetic import synthetic_home  # noqa: E402

HOME = "bench"
PROBE = "r0o0"  # a small object in the kitchen (room0), present at every size: Q4's given object
MOVER = "r0o1"  # the object that the move benchmark shifts back and forth by 1 cm
PREFIX = f"PREFIX : <{H}>\n"
QUERY_NAMES = ("Q1", "Q2", "Q3", "Q4")

Row = tuple[str | None, ...]  # one answer row: IRIs (None where OPTIONAL is unbound)


def sparql_texts(home: str) -> dict[str, str]:
    """The four queries as plain SPARQL over materialised types (no property paths)."""
    probe = object_iri(home, PROBE)
    return {
        "Q1": PREFIX + "SELECT ?o ?h WHERE { ?o a :Pickable ; :canBeHeatedBy ?h }",
        "Q2": PREFIX + "SELECT ?r ?c WHERE { ?r a :Openable, :Receptacle ; :isOpen false . OPTIONAL { ?c :inside ?r } }",
        "Q3": PREFIX + "SELECT ?o ?t WHERE { ?o a :Fillable, :Pickable ; :onTopOf ?t . ?t a :Table }",
        "Q4": PREFIX + f"SELECT ?h WHERE {{ <{probe}> :inRoom ?room . ?h a :Heatable, :Receptacle ; :inRoom ?room }}",
    }


def move_update(home: str, x: float) -> str:
    """SPARQL Update moving MOVER to x (its four pose triples deleted and inserted)."""
    s = f"<{object_iri(home, MOVER)}>"
    return (PREFIX + f"DELETE {{ {s} :x ?x ; :y ?y ; :z ?z ; :yaw ?w }}\n"
            f"INSERT {{ {s} :x \"{x!r}\"^^<{XSD_DOUBLE}> ; :y ?y ; :z ?z ; :yaw ?w }}\n"
            f"WHERE {{ {s} :x ?x ; :y ?y ; :z ?z ; :yaw ?w }}")


@dataclass
class Result:
    """One line of the table: an engine's figure for one query (or load / move) at one size."""

    engine: str
    objects: int
    query: str
    rows: int | None
    median_ms: float
    vs_owlready2: float | None  # median / owlready2's median (< 1: faster than owlready2)
    per_s: float | None  # updates per second (move only)
    n: int  # timed runs
    note: str = ""


# --- timing ------------------------------------------------------------------------------------

def timed(fn: Callable[[], Any], repeat: int, budget_s: float) -> tuple[list[float], Any]:
    """Run `fn` up to `repeat` times (at least once, stopping when `budget_s` is spent); times in s, first result.

    The garbage collector is off while it times (as timeit does): this process holds every engine's
    data, so a collection of all of it can land on whichever engine happens to allocate (owlready2's
    Q4 at 10k: 1.3 ms in a process of its own, 1.96-2.14 ms medians here with it on, 1.21-1.44 off).
    """
    times: list[float] = []
    first = None
    was_on = gc.isenabled()
    gc.disable()
    try:
        start = time.perf_counter()
        while len(times) < repeat and (not times or time.perf_counter() - start < budget_s):
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
            if first is None:
                first = out
    finally:
        if was_on:
            gc.enable()
    return times, first


# --- engines -----------------------------------------------------------------------------------

class Engine:
    """What the bench runs on each engine: the four queries (rows as IRI tuples) and one move."""

    name = ""
    note = ""
    durable = True

    def query(self, q: str) -> list[Row]:
        raise NotImplementedError

    def move(self, x: float) -> None:
        raise NotImplementedError

    def answered_by(self, q: str) -> str:
        """What answered the last run of a query, where the engine says (the table's note)."""
        return ""

    def close(self) -> None:
        pass


class KbApi(Engine):
    """Our World API: the planning questions answered from the in-process image of the home."""

    name = "kb"

    def __init__(self, world: World, home: str) -> None:
        self.world, self.home = world, home
        self.pose = world.get(home, MOVER).pose

    def query(self, q: str) -> list[Row]:
        return getattr(self, q.lower())()

    def q1(self) -> list[Row]:
        return [(self.iri(o.id), self.iri(h.id)) for o, hs in self.world.heatable(self.home)
                if "Pickable" in o.types for h in hs]

    def q2(self) -> list[Row]:
        return [(self.iri(r.id), self.iri(c.id) if c else None)
                for r, contents in self.world.closed_receptacles(self.home) for c in (contents or [None])]

    def q3(self) -> list[Row]:
        w, home = self.world, self.home
        return [(self.iri(o.id), self.iri(o.relations.on_top_of))
                for o in w.objects(home, affordance="Fillable")
                if "Pickable" in o.types and o.relations.on_top_of
                and "Table" in w.get(home, o.relations.on_top_of).types]

    def q4(self) -> list[Row]:
        w, home = self.world, self.home
        room = w.get(home, PROBE).room
        return [(self.iri(h.id),) for h in w.objects(home, room=room, affordance="Heatable") if "Receptacle" in h.types]

    def move(self, x: float) -> None:
        p = self.pose
        self.world.move(self.home, MOVER, {"x": x, "y": p.y, "z": p.z, "yaw": p.yaw})

    def iri(self, oid: str) -> str:
        return object_iri(self.home, oid)


class KbSparql(Engine):
    """The same world through `world.query` (pyoxigraph on disk) and `world.sparql_update`."""

    name = "kb-sparql"
    note = "move: world.sparql_update"

    def __init__(self, world: World, home: str) -> None:
        self.world, self.home = world, home
        self.texts = sparql_texts(home)

    def query(self, q: str) -> list[Row]:
        # A solution's terms by position, in the SELECT order: reading them by variable name cost
        # more than the query at 10k (pyoxigraph resolves each name per row: 17 ms of Q1's 42 ms).
        return [tuple([None if t is None else t.value for t in s])
                for s in self.world.query(self.texts[q], home=self.home)]

    def move(self, x: float) -> None:
        self.world.sparql_update(move_update(self.home, x), home=self.home)


class Owlready(Engine):
    """owlready2's native SPARQL engine on a SQLite quadstore; a move is an update plus World.save()."""

    name = "owlready2"
    note = "move: SPARQL update + World.save()"

    def __init__(self, nt: bytes, path: Path, home: str) -> None:
        import owlready2

        self.home = home
        self.world = owlready2.World(filename=str(path))
        self.onto = self.world.get_ontology("https://w3id.org/semantic-twin/bench-export/")
        self.onto.load(fileobj=io.BytesIO(nt), format="ntriples")
        self.world.save()
        self.texts = sparql_texts(home)

    def query(self, q: str) -> list[Row]:
        return [tuple([_owl_term(v) for v in row]) for row in self.world.sparql(self.texts[q])]

    def move(self, x: float) -> None:
        with self.onto:  # owlready2 adds the inserted triples to the ontology of the `with` block
            self.world.sparql(move_update(self.home, x))
        self.world.save()

    def close(self) -> None:
        self.world.close()


def _owl_term(v: Any) -> str | None:
    if v is None:
        return None
    return getattr(v, "iri", None) or str(v)


class Rdflib(Engine):
    """rdflib's in-memory Graph with its own SPARQL evaluator (moves are not durable)."""

    name = "rdflib"
    note = "in memory: moves not durable"
    durable = False

    def __init__(self, nt: bytes, home: str) -> None:
        import rdflib

        self.home = home
        self.graph = rdflib.Graph()
        self.graph.parse(data=nt, format="nt")
        self.texts = sparql_texts(home)

    def query(self, q: str) -> list[Row]:
        return [tuple([None if v is None else str(v) for v in row]) for row in self.graph.query(self.texts[q])]

    def move(self, x: float) -> None:
        self.graph.update(move_update(self.home, x))


class KbHttp(Engine):
    """The same store behind `semantic-twin serve --data DIR`: each query a GET /sparql?home= on one keep-alive
    connection, its JSON results parsed into rows here (what a SPARQL client does).

    Its workers answer from their in-memory copies of the home once they have built them (each on its
    first miss, answering from the store meanwhile): the warm-up waits for that, up to `warm_s`, and
    the note says which answered (the response's Server-Timing)."""

    name = "kb-http"

    def __init__(self, data: Path, home: str, warm_s: float = 30.0) -> None:
        self.home, self.texts = home, sparql_texts(home)
        self.port = free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "semantic_twin.app.cli", "serve", "--data", str(data), "--port", str(self.port),
             "--token", "bench"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_up(self.port, "/health", self.proc)
        self.conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=120)
        self.sources: dict[str, str] = {}
        t0, in_a_row = time.perf_counter(), 0
        while in_a_row < 4 and time.perf_counter() - t0 < warm_s:  # 4 in a row: both workers have their copy
            self.query("Q4")
            in_a_row = in_a_row + 1 if self.sources["Q4"] == "copy" else 0
            time.sleep(0.05)
        self.warm_s = time.perf_counter() - t0
        print(f"  kb-http warm-up: {self.warm_s:.1f} s until {'copies' if in_a_row >= 4 else 'the store'} answered",
              flush=True)

    def answered_by(self, q: str) -> str:
        return {"copy": "the workers' copies", "store": "the on-disk store"}.get(self.sources.get(q, ""), "")

    def query(self, q: str) -> list[Row]:
        self.conn.request("GET", "/sparql?" + urlencode({"query": self.texts[q], "home": self.home}),
                          headers={"Accept": "application/sparql-results+json", "Authorization": "Bearer bench"})
        r = self.conn.getresponse()
        body = r.read()
        if r.status != 200:
            raise RuntimeError(f"/sparql {q}: HTTP {r.status}: {body[:300]!r}")
        self.sources[q] = (r.getheader("Server-Timing") or "").split(";")[0]
        doc = json.loads(body)
        names = doc["head"]["vars"]
        return [tuple(b[n]["value"] if n in b else None for n in names) for b in doc["results"]["bindings"]]

    def close(self) -> None:
        self.conn.close()
        stop(self.proc)


# --- one size ----------------------------------------------------------------------------------

def export_nt(world: World, home: str) -> bytes:
    """The home graph plus the asserted ontology graph as N-Triples (types are materialised already)."""
    graphs = (home_iri(home), ONTOLOGY_GRAPH)
    out = []
    for g in graphs:
        triples = world.query(f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH <{g}> {{ ?s ?p ?o }} }}")
        out.append(ox.serialize(triples, format=ox.RdfFormat.N_TRIPLES))
    return b"".join(out)


SHORT_S = 0.005  # a query this fast is run until FILL_S has passed (at most FILL_RUNS times): 5 runs of
FILL_S = 0.3     # a 1 ms query through HTTP gave medians 1.18-1.51 ms in three runs of this script
FILL_RUNS = 200


def bench_queries(engine: Engine, size: int, repeat: int, budget_s: float) -> tuple[list[Result], dict[str, list[Row]]]:
    results, answers = [], {}
    for q in QUERY_NAMES:
        times, rows = timed(lambda: engine.query(q), repeat, budget_s)
        if statistics.median(times) < SHORT_S:  # the same rule for every engine
            more, _ = timed(lambda: engine.query(q), FILL_RUNS, FILL_S)
            times += more
        answers[q] = rows
        results.append(Result(engine.name, size, q, len(rows), 1e3 * statistics.median(times), None, None, len(times),
                              engine.answered_by(q)))
        print(f"  {engine.name:10s} {q}: {len(rows):7d} rows  {results[-1].median_ms:10.2f} ms  (n={len(times)})",
              flush=True)
    return results, answers


def paired(engine: Engine, owl: Engine, size: int, repeat: int, budget_s: float) -> list[Result]:
    """Each query on `engine` and on owlready2 in alternating rounds (ab, ba, …), GC off: the ratio of two
    medians taken in the same minutes. This VM's speed drifts by tens of % between runs (BENCHMARKS)."""
    out = []
    was_on = gc.isenabled()
    gc.disable()
    try:
        for q in QUERY_NAMES:
            times: dict[str, list[float]] = {engine.name: [], owl.name: []}
            start, i = time.perf_counter(), 0
            while len(times[owl.name]) < repeat or (
                    time.perf_counter() - start < FILL_S and len(times[owl.name]) < FILL_RUNS):
                for e in ((engine, owl) if i % 2 == 0 else (owl, engine)):
                    t0 = time.perf_counter()
                    e.query(q)
                    times[e.name].append(time.perf_counter() - t0)
                i += 1
                if time.perf_counter() - start > budget_s:
                    break
            mine, theirs = (1e3 * statistics.median(times[n]) for n in (engine.name, owl.name))
            out.append(Result(f"{engine.name}:paired", size, q, None, mine, mine / theirs, None, len(times[owl.name]),
                              f"owlready2 {theirs:.2f} ms in the same rounds"))
            print(f"  {engine.name:10s} {q} paired with owlready2: {mine:.2f} vs {theirs:.2f} ms "
                  f"({mine / theirs:.2f}×, {i} rounds)", flush=True)
    finally:
        if was_on:
            gc.enable()
    return out


def bench_move(engine: Engine, size: int, moves: int, budget_s: float, x0: float) -> Result:
    """Shift MOVER by +1 cm and back, `moves` times (or until `budget_s` is spent)."""
    xs = (x0 + 0.01, x0)
    k = [0]

    def one() -> None:
        engine.move(xs[k[0] % 2])
        k[0] += 1

    times, _ = timed(one, moves, budget_s)
    if k[0] % 2:
        engine.move(xs[1])  # leave the object where it was, so later engines see the same data
    total = sum(times)
    note = engine.note if engine.name != "kb" else "world.move (one durable transaction)"
    r = Result(engine.name, size, "move", None, 1e3 * statistics.median(times), None, len(times) / total, len(times), note)
    print(f"  {engine.name:10s} move: {r.median_ms:8.3f} ms median, {r.per_s:8.0f} updates/s (n={len(times)})", flush=True)
    return r


def check_same(answers: dict[str, dict[str, list[Row]]], size: int) -> None:
    """Every engine returns the same rows as `kb` for every query (counts printed, sets compared)."""
    ref = answers["kb"]
    for q in QUERY_NAMES:
        counts = {e: len(a[q]) for e, a in answers.items()}
        print(f"  rows {q} @ {size}: " + ", ".join(f"{e}={c}" for e, c in counts.items()), flush=True)
        assert len(set(counts.values())) == 1, f"{q} at {size} objects: row counts differ: {counts}"
        want = sorted(ref[q], key=repr)
        for e, a in answers.items():
            assert sorted(a[q], key=repr) == want, f"{q} at {size} objects: {e} returns other rows than kb"


def run_size(size: int, args: argparse.Namespace, onto: Ontology, tmp: Path) -> list[Result]:
    print(f"\n## {size} objects", flush=True)
    results: list[Result] = []
    answers: dict[str, dict[str, list[Row]]] = {}

    world = World.open(tmp / f"kb{size}", ontology=onto)
    t0 = time.perf_counter()
    synthetic_home(world, HOME, size, seed=args.seed)
    load_s = time.perf_counter() - t0
    n_obj = len(world.objects(HOME))
    print(f"  kb         load: {load_s:.2f} s ({n_obj} objects)", flush=True)
    results.append(Result("kb", size, "load", n_obj, 1e3 * load_s, None, None, 1, "synthetic_home wall time"))
    nt = export_nt(world, HOME)
    n_triples = nt.count(b"\n")
    x0 = world.get(HOME, MOVER).pose.x
    if args.move_only:  # the durable write path alone, e.g. before and after a change to World.move
        for _ in range(args.move_repeats):
            results.append(bench_move(KbApi(world, HOME), size, args.moves, args.budget, x0))
        world.close()
        return results

    kb = KbApi(world, HOME)
    sp = KbSparql(world, HOME)
    for eng in (kb, sp):
        res, answers[eng.name] = bench_queries(eng, size, args.repeat, args.budget)
        results += res

    gc.collect()
    t0 = time.perf_counter()
    owl = Owlready(nt, tmp / f"owl{size}.sqlite3", HOME)
    owl_load = time.perf_counter() - t0
    print(f"  owlready2  load: {owl_load:.2f} s ({n_triples} triples)", flush=True)
    results.append(Result("owlready2", size, "load", n_triples, 1e3 * owl_load, None, None, 1,
                          "ntriples parse into SQLite + save"))
    res, answers["owlready2"] = bench_queries(owl, size, args.repeat, args.budget)
    results += res

    rdf = None
    if size <= args.rdflib_max:
        t0 = time.perf_counter()
        rdf = Rdflib(nt, HOME)
        rdf_load = time.perf_counter() - t0
        print(f"  rdflib     load: {rdf_load:.2f} s", flush=True)
        results.append(Result("rdflib", size, "load", n_triples, 1e3 * rdf_load, None, None, 1, "ntriples parse"))
        res, answers["rdflib"] = bench_queries(rdf, size, 1, 0.0)
        results += res

    check_same(answers, size)
    kb_answers = answers["kb"]
    pairs = paired(sp, owl, size, args.repeat, args.budget)

    moves = args.moves
    results.append(bench_move(kb, size, moves, args.budget, x0))
    results.append(bench_move(sp, size, moves, args.budget, x0))
    results.append(bench_move(owl, size, moves, args.budget, x0))
    if rdf is not None:
        results.append(bench_move(rdf, size, moves, args.budget, x0))

    world.close()
    if not args.no_http:  # the server opens the store the world has just closed
        web = KbHttp(tmp / f"kb{size}", HOME)
        try:
            res, answers = bench_queries(web, size, args.repeat, args.budget)
            results += res
            check_same({"kb": kb_answers, "kb-http": answers}, size)
            pairs += paired(web, owl, size, args.repeat, args.budget)
        finally:
            web.close()
    owl.close()
    add_ratios(results)
    return results + pairs


def add_ratios(results: list[Result]) -> None:
    """vs_owlready2 = median / owlready2's median for the same size and query."""
    base = {(r.objects, r.query): r.median_ms for r in results if r.engine == "owlready2"}
    for r in results:
        b = base.get((r.objects, r.query))
        if b:
            r.vs_owlready2 = r.median_ms / b


# --- report ------------------------------------------------------------------------------------

COLUMNS = ("engine", "objects", "query", "rows", "median_ms", "vs_owlready2", "per_s", "n", "note")


def _cell(v: Any, col: str) -> str:
    if v is None:
        return "—"
    if col == "median_ms":
        return f"{v:,.3f}" if v < 10 else f"{v:,.1f}"
    if col == "vs_owlready2":
        return f"{v:.2f}×"
    if col == "per_s":
        return f"{v:,.0f}"
    return str(v)


def markdown(results: list[Result]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in results:
        d = asdict(r)
        lines.append("| " + " | ".join(_cell(d[c], c) for c in COLUMNS) + " |")
    return "\n".join(lines)


def targets(results: list[Result]) -> list[str]:
    """The issue's targets, met or missed (reported, never asserted)."""
    out = []
    by = {(r.engine, r.objects, r.query): r for r in results}
    sizes = sorted({r.objects for r in results})
    mid = 10000 if 10000 in sizes else sizes[-1]
    for eng in ("kb", "kb-sparql", "kb-http"):
        for q in QUERY_NAMES:
            r, o = by.get((eng, mid, q)), by.get(("owlready2", mid, q))
            if r and o:
                ok = "met" if r.median_ms <= o.median_ms else "MISSED"
                out.append(f"- {eng} {q} at {mid} objects: {r.median_ms:.2f} ms vs owlready2 {o.median_ms:.2f} ms — {ok}")
            p = by.get((f"{eng}:paired", mid, q))
            if p and p.vs_owlready2 is not None:
                out.append(f"  paired: {p.median_ms:.2f} ms, {p.note} ({p.vs_owlready2:.2f}×) — "
                           f"{'met' if p.vs_owlready2 <= 1 else 'MISSED'}")
    for s in sizes:
        r = by.get(("kb", s, "move"))
        if r:
            out.append(f"- kb durable moves at {s} objects: {r.per_s:,.0f}/s (target ≥ 2,000) — "
                       f"{'met' if r.per_s >= 2000 else 'MISSED'}")
    sp = {s: by[("kb-sparql", s, "move")].median_ms for s in sizes if ("kb-sparql", s, "move") in by}
    if mid in sp:
        out.append(f"- kb-sparql one-object update at {mid} objects: {sp[mid]:.2f} ms median (target ≤ 20 ms) — "
                   f"{'met' if sp[mid] <= 20 else 'MISSED'}")
    if 1000 in sp and 100000 in sp:
        ratio = sp[100000] / sp[1000]
        out.append(f"- kb-sparql update at 100k vs 1k: {ratio:.2f}× (target ≤ 2×) — {'met' if ratio <= 2 else 'MISSED'}")
    big = max(sizes)
    r = by[("kb", big, "load")]
    goal = "target ≤ 10 s at 100k" if big >= 100000 else "100k not run"
    verdict = ("met" if r.median_ms <= 10000 else "MISSED") if big >= 100000 else "—"
    out.append(f"- kb load of {big} objects: {r.median_ms / 1e3:.2f} s ({goal}) — {verdict}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="1000,10000,100000", help="comma-separated object counts")
    ap.add_argument("--repeat", type=int, default=5, help="runs per query (median reported)")
    ap.add_argument("--moves", type=int, default=500, help="move-one-object updates per engine")
    ap.add_argument("--budget", type=float, default=5.0, help="stop repeating a query or move after this many s")
    ap.add_argument("--rdflib-max", type=int, default=10000, help="largest size run on rdflib (repeat 1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--move-only", action="store_true", help="only load the homes and time world.move")
    ap.add_argument("--move-repeats", type=int, default=3, help="with --move-only: move runs per size")
    ap.add_argument("--no-http", action="store_true", help="skip the kb-http engine (/sparql of semantic-twin serve)")
    ap.add_argument("--json", type=Path, help="write the rows as a JSON list here")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]

    results: list[Result] = []
    print("load average at start: %.2f %.2f %.2f (2-core VM: > 1 means others compete for the CPU)" % os.getloadavg())
    with tempfile.TemporaryDirectory(prefix="bench-kb-") as d:
        tmp = Path(d)
        onto = Ontology.bundled(cache_dir=tmp / "cache")  # classified once, shared by every size
        for size in sizes:
            results += run_size(size, args, onto, tmp)
            if args.json:  # written after every size, so a long run leaves partial results
                write_json(args.json, results)

    print("load average at end: %.2f %.2f %.2f" % os.getloadavg())
    print("\n" + markdown(results))
    print("\nTargets:\n" + "\n".join(targets(results)))
    return 0


def write_json(path: Path, results: list[Result]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([asdict(r) for r in results], indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main())
