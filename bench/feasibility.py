"""Task-feasibility benchmark (issue 5): one action on the paper lab, IK and collision checks included.

Each case plans one action from the scene's own state (TIAGo 1.5 m north of table2), every check
included: ontology and state checks, and for each kinematic check the whole arm motion
(`kinematics.grasp.plan_grasp`: reach, approach, fingers closed to contact, lift, carry; `plan_place`:
reach, insert, lower, open, retreat, the microwave as walls and door; `plan_grasp(touch=True)` for
handles), every segment densely checked against the world and the robot itself, or `search_base_pose`
where the current pose is out of reach. The robot model is loaded and its collision data built once
before timing (reported separately). The former target (`pick cup` median <= 50 ms, set when only the
approach → grasp segment was checked) is reported, not required.

    python bench/feasibility.py --repeats 30 --json bench_feasibility.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from semantic_twin.tasks import Planner, Reach, default_robot  # noqa: E402
from semantic_twin.world import World  # noqa: E402

HOME = "paper_lab"
CASES: list[tuple[str, str, dict]] = [
    ("pick", "cup", {}),  # the target case: base-pose search (the cup is out of reach) + grasp
    ("pick", "cup", {"near": True}),  # from a base pose 0.8 m from the cup (no search)
    ("heat", "pot", {"appliance": "microwave"}),  # refused by the rule: no kinematics at all
    ("open", "microwave", {}),
    ("heat", "cup", {}),  # the whole errand: 5 manipulation steps, 2 base moves
    ("heat", "milk", {}),
]
TARGET_MS = 50.0


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    default_robot()
    load_s = time.perf_counter() - t0
    world = World.open(None)
    world.load_bundled_scene(HOME)
    near = world.fork(HOME)
    near.update(HOME, "tiago", pose={"x": 3.34, "y": -2.45, "z": 0.0, "yaw": -1.5707963267948966})
    reach = Reach()
    t0 = time.perf_counter()
    reach.warm_up()  # the robot's self-collision pairs, bounding volumes and reach bound
    warm_s = time.perf_counter() - t0
    planners = {False: Planner(world, reach=reach), True: Planner(near, reach=reach)}
    repeats = args.repeats
    rows = []
    for action, obj, extra in CASES:
        extra = dict(extra)
        p = planners[extra.pop("near", False)]
        p.feasibility(HOME, action, obj, **extra)  # warm
        times, result = [], None
        for _ in range(repeats):
            t = time.perf_counter()
            result = p.feasibility(HOME, action, obj, **extra)
            times.append((time.perf_counter() - t) * 1000)
        times.sort()
        rows.append({
            "case": f"{action} {obj}" + (f" ({', '.join(f'{k}={v}' for k, v in extra.items())})" if extra else "")
                    + (" from near table2" if p is planners[True] else ""),
            "feasible": result.feasible,
            "steps": len(result.plan),
            "kinematic_checks": sum(c.kind == "kinematic" for c in result.checks),
            "median_ms": statistics.median(times),
            "p95_ms": times[min(len(times) - 1, int(0.95 * len(times)))],
            "repeats": repeats,
        })
    print(f"robot model load {load_s * 1000:.0f} ms, collision data + reach bound "
          f"{warm_s * 1000:.0f} ms (once per process); {os.cpu_count()} CPUs, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("| case | feasible | plan steps | kinematic checks | median ms | p95 ms | repeats |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['feasible']} | {r['steps']} | {r['kinematic_checks']} | {r['median_ms']:.1f} | "
              f"{r['p95_ms']:.1f} | {r['repeats']} |")
    target = rows[0]["median_ms"]
    print(f"target: pick cup median {target:.1f} ms {'<=' if target <= TARGET_MS else '>'} {TARGET_MS:.0f} ms "
          f"({'met' if target <= TARGET_MS else 'NOT met'})")
    if args.json:
        args.json.write_text(json.dumps({"robot_load_ms": load_s * 1000,
                                         "warm_ms": warm_s * 1000, "rows": rows}, indent=2))
    return rows


if __name__ == "__main__":
    main()
