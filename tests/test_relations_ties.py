"""Ties between supports or containers are broken by a stated rule (highest / smallest, then nearest, then id),
so relations do not depend on the process: the same in processes with different hash seeds, and the same
when a home is re-derived from its triples."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Two equal tables at the same height under one cup (equidistant: the id decides), a mug nearer one of them
# (the distance decides), and a carton inside two equal fridges that overlap exactly.
SCRIPT = r"""
import json, shutil, sys
from pathlib import Path
from semantic_twin.world import World
data = Path(sys.argv[1])
world = World.open(data)
world.create_home("ties")
T = {"x": 1.0, "y": 1.0, "z": 0.75}
for oid, x in (("table_b", 0.1), ("table_a", -0.1), ("table_c", 0.1)):
    world.add("ties", id=oid, cls="DiningTable", pose={"x": x, "y": 0.0}, size=T)
world.add("ties", id="cup", cls="Cup", pose={"x": 0.0, "y": 0.0, "z": 0.75}, size={"x": 0.08, "y": 0.08, "z": 0.1})
world.add("ties", id="mug", cls="Mug", pose={"x": 0.3, "y": 0.2, "z": 0.75}, size={"x": 0.08, "y": 0.08, "z": 0.1})
F = {"x": 0.8, "y": 0.7, "z": 1.8}
for oid in ("fridge_z", "fridge_m", "fridge_b"):
    world.add("ties", id=oid, cls="Fridge", pose={"x": 5.0, "y": 5.0}, size=F)
world.add("ties", id="milk", cls="MilkCarton", pose={"x": 5.0, "y": 5.0, "z": 0.5}, size={"x": 0.1, "y": 0.1, "z": 0.2})
live = {o.id: o.relations.as_dict() for o in world.objects("ties")}
world.close()
shutil.rmtree(data / "snapshots", ignore_errors=True)  # the next open re-derives the home from its triples
again = World.open(data)
rederived = {o.id: o.relations.as_dict() for o in again.objects("ties")}
again.close()
print(json.dumps({"live": live, "rederived": rederived}, sort_keys=True))
"""


def _run(seed: str, data: Path) -> dict:
    env = {**os.environ, "PYTHONHASHSEED": seed}
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(data)], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_ties_follow_the_rule_whatever_the_hash_seed(tmp_path: Path) -> None:
    runs = [_run(seed, tmp_path / f"seed{seed}") for seed in ("0", "1", "2", "3")]
    first = runs[0]["live"]
    assert first["cup"]["onTopOf"] == "table_a"  # equidistant from table_a and table_b: the smaller id
    assert first["mug"]["onTopOf"] == "table_b"  # table_b and table_c coincide, nearer than table_a: the id
    assert first["milk"]["inside"] == "fridge_b"  # equal fridges in the same place: the smallest id
    for run in runs:
        assert run["live"] == first
        assert run["rederived"] == run["live"]  # relation for relation
