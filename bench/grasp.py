"""Grasp-planning bench: collision checks (convex hulls against surface meshes) and the whole grasp.

On the tests' table-and-cup scene (tests/test_kinematics_motion.py); the placement into the microwave is
measured on the paper lab by bench/feasibility.py (heat cup):

    python bench/grasp.py --repeats 10 --json bench/results/grasp.json

Solid links: the same scene checks with the robot's collision meshes as coal surface meshes
(TiagoModel(solid=False)) and as their convex hulls (the default); and on random configurations among
20 boxes of 3 cm scattered in front of the robot, how often the two disagree (hull collides, mesh does not:
a box inside a link, or in a concave pocket the hull fills).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kinematics.collision import CollisionScene, WorldObstacle  # noqa: E402
from kinematics.base_pose import find_base_pose  # noqa: E402
from kinematics.grasp import plan_grasp  # noqa: E402
from kinematics.grasp_poses import READY_CONFIGURATION, BasePose, GraspObject  # noqa: E402
from kinematics.robot import TiagoModel  # noqa: E402

TABLE = WorldObstacle("table1", pin.SE3(np.eye(3), np.array([1.0, 0.0, 0.36])), (0.6, 0.8, 0.72))
BOARD = WorldObstacle("board", pin.SE3(np.eye(3), np.array([0.7, -0.1, 0.78])), (0.3, 0.5, 0.01))
CUP = GraspObject("cup", 0.8, -0.1, 0.72, 0.0, (0.08, 0.08, 0.12))
BASE = BasePose(0.2, -0.3, 0.0)


def _time(fn, repeats: int) -> tuple[float, float, object]:
    out = fn()  # warm (and the answer)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1000)
    times.sort()
    return statistics.median(times), times[min(len(times) - 1, int(0.95 * len(times)))], out


def describe(x) -> str:
    """One line per result kind."""
    if x is None:
        return "None"
    if isinstance(x, CollisionScene):
        return f"{len(x.geometry_model.collisionPairs)} world pairs"
    if hasattr(x, "ok"):
        if not x.ok:
            return x.reason[:80]
        segs = " → ".join(s.name for s in x.segments)
        configs = sum(s.collision.checked_configurations for s in x.segments)
        return f"ok, candidate {x.candidate}: {segs} ({configs} configurations checked)"
    extra = f", {x.pair_checks} pair tests" if hasattr(x, "pair_checks") else ""
    return f"{'collision' if x.in_collision else 'free'}, {x.checked_configurations} configurations{extra}"


def disagreement(solid: TiagoModel, hollow: TiagoModel, samples: int, seed: int = 0) -> dict:
    """Hull vs mesh verdicts on random configurations among 20 small boxes in front of the robot."""
    rng = np.random.default_rng(seed)
    boxes = tuple(WorldObstacle(f"b{k}", pin.SE3(np.eye(3), rng.uniform([0.35, -0.7, 0.4], [0.9, 0.5, 1.4])),
                                (0.03, 0.03, 0.03)) for k in range(20))
    a = CollisionScene(solid, pin.SE3.Identity(), boxes, self_collision=False)
    b = CollisionScene(hollow, pin.SE3.Identity(), boxes, self_collision=False)
    counts = {"configurations": samples, "both": 0, "hull_only": 0, "mesh_only": 0, "neither": 0}
    for _ in range(samples):
        q = solid.random_configuration(rng)
        ha, hb = a.check(q).in_collision, b.check(q).in_collision
        counts["both" if ha and hb else "hull_only" if ha else "mesh_only" if hb else "neither"] += 1
    return counts


def main(argv: list[str] | None = None) -> list[tuple]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--samples", type=int, default=500, help="random configurations of the hull/mesh comparison")
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    robot = TiagoModel()
    load_ms = (time.perf_counter() - t0) * 1000
    hollow = TiagoModel(solid=False)
    w_T_b = BASE.world_T_base()
    grasped = plan_grasp(robot, CUP, BASE, obstacles=[TABLE])
    trajectory = next(s.trajectory for s in grasped.segments if s.name == "approach")  # the plan's own
    q_ready = np.array(READY_CONFIGURATION)

    cases = []
    for label, model in (("convex hulls", robot), ("surface meshes", hollow)):
        scene = CollisionScene(model, w_T_b, (TABLE,))
        cases += [(f"[{label}] scene.check(READY_CONFIGURATION)", lambda s=scene: s.check(q_ready)),
                  (f"[{label}] check_trajectory, the grasp's approach ({len(trajectory)} samples)",
                   lambda s=scene: s.check_trajectory(trajectory))]
    cases += [
        ("plan_grasp cup from (0.2, -0.3): reach → approach → close → lift → carry",
         lambda: plan_grasp(robot, CUP, BASE, obstacles=[TABLE])),
        ("plan_grasp, board through the cup (collision)", lambda: plan_grasp(robot, CUP, BASE, obstacles=[TABLE, BOARD])),
        ("plan_grasp from (-1, 0) (unreachable)",
         lambda: plan_grasp(robot, CUP, BasePose(-1.0, 0.0, 0.0), obstacles=[TABLE])),
        ("find_base_pose cup, [table]", lambda: find_base_pose(robot, CUP, [TABLE])),
    ]
    rows = []
    for name, fn in cases:
        med, p95, out = _time(fn, args.repeats)
        rows.append((name, med, p95, args.repeats, describe(out)))
    counts = disagreement(robot, hollow, args.samples)
    print(f"robot load {load_ms:.0f} ms ({robot.solid_meshes} meshes made convex); {os.cpu_count()} CPUs, "
          f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("| case | median ms | p95 ms | repeats | result |")
    print("|---|---|---|---|---|")
    for name, med, p95, n, res in rows:
        print(f"| {name} | {med:.2f} | {p95:.2f} | {n} | {res} |")
    print(f"\nhull vs mesh on {counts['configurations']} random configurations among 20 boxes of 3 cm: "
          f"both collide {counts['both']}, hull only {counts['hull_only']}, mesh only {counts['mesh_only']}, "
          f"neither {counts['neither']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": [{"case": name, "median_ms": med, "p95_ms": p95, "repeats": n,
                                                   "result": res} for name, med, p95, n, res in rows],
                                         "hull_vs_mesh": counts}, indent=2))
    return rows


if __name__ == "__main__":
    main()
