"""IK benchmark: the improved solver against TRAC-IK Speed and Distance in one run, on three target sets and on paths.

Target sets (every method solves the same targets from the same seed, the middle of each joint range):

* uniform   — random joint configurations uniform within the URDF limits, their forward kinematics;
* task      — side grasps in front of the robot at table height: hand_grasping_frame 0.45–0.80 m ahead,
              0.45 m left to 0.35 m right of the shoulder line, 0.65–0.95 m high, fingers horizontal,
              approach turned ±0.8 rad about the vertical, spread axis up or down (some may be unreachable);
* near-limit — configurations with 2–3 joints within 5 % of a limit (the side drawn at random), their FK.

Success is re-checked with our Pinocchio FK at 1 mm / 0.01 rad and within the limits, whatever the
method reports; motion = mean Σ[ω_k(θ_k − seed_k)]² over successes. Every method gets the same wall-clock
budget (--budget-ms, TRAC-IK's timeout).

Path section: sequential targets every 1 cm along 30 cm straight lines, orientation fixed, each target
seeded with the method's own previous solution (the line's start solved from a known configuration).
Reported per method: lines solved (every point), steps > 0.1 / > 0.5 rad (largest joint change between
consecutive solutions) and the largest step; for ours, the steps > 0.1 rad where TRAC-IK Distance from
the same seed finds a solution ≤ 0.1 rad away ("missed near solutions", the requirement is 0).

    python bench/ik.py --targets 300 --lines 20 --json bench/results/ik.json
    python bench/ik.py --targets 300 --lines 0 --cpu-load 2     # success with 2 busy processes beside
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kinematics.ik import solve_ik, solve_ik_batch  # noqa: E402
from kinematics.robot import TiagoModel  # noqa: E402

TOL_POS = 1e-3
TOL_ROT = 0.01
GRASP_FRAME = "hand_grasping_frame"
STEP_SMALL_RAD = 0.1
STEP_LARGE_RAD = 0.5

Solver = Callable[[pin.SE3, np.ndarray], "np.ndarray | None"]


@dataclass
class Row:
    """One method's line of a target-set table."""

    targets: str
    method: str
    success: float
    median_ms: float
    p95_ms: float
    motion: float
    n: int
    note: str = ""
    mean_ms: float = float("nan")


@dataclass
class PathRow:
    """One method's line of the path table."""

    method: str
    lines: int
    solved: int
    steps_over_small: int
    steps_over_large: int
    largest_step_rad: float
    missed_near: int | None = None  # ours only: steps > 0.1 rad where TRAC-IK Distance found one ≤ 0.1 rad


def _errors(robot: TiagoModel, q: np.ndarray, target: pin.SE3) -> tuple[float, float]:
    M = robot.fk(q)
    return float(np.linalg.norm(M.translation - target.translation)), float(
        np.linalg.norm(pin.log3(target.rotation @ M.rotation.T)))


def _ok(robot: TiagoModel, q: np.ndarray | None, target: pin.SE3) -> bool:
    if q is None:
        return False
    pos, rot = _errors(robot, q, target)
    return pos <= TOL_POS and rot <= TOL_ROT and robot.limits.contains(q, eps=1e-7)


def _run(robot: TiagoModel, label: str, name: str, targets: list[pin.SE3], seed: np.ndarray, solve: Solver,
         note: str = "") -> Row:
    times, motions, ok = [], [], 0
    for target in targets:
        t0 = time.perf_counter()
        q = solve(target, seed)
        times.append(time.perf_counter() - t0)
        if _ok(robot, q, target):
            ok += 1
            motions.append(robot.motion_cost(q, seed))
    ms = np.array(times) * 1e3
    return Row(label, name, ok / len(targets), float(np.median(ms)), float(np.percentile(ms, 95)),
               float(np.mean(motions)) if motions else float("nan"), len(targets), note, float(np.mean(ms)))


def tracik_solver(robot: TiagoModel, mode: str, timeout_s: float) -> Solver:
    """TRAC-IK (pytracik) on the same 7 joints and tool frame; solve(base_T_tool, seed) → q or None."""
    import pytracik  # the pybind module; the trac_ik wrapper class breaks on numpy 2

    # The chain starts at torso_lift_link so that TRAC-IK solves the same 7 joints (torso locked).
    urdf = robot.urdf_path.read_text()
    solver = pytracik.TRAC_IK("torso_lift_link", robot.tool_frame, urdf, timeout_s, 1e-5,
                              getattr(pytracik.SolveType, mode))
    # pytracik 0.0.3 parses every limit of this URDF as 0: set them explicitly.
    pytracik.set_joint_limits(solver, list(robot.limits.lower), list(robot.limits.upper))
    base_T_torso = robot.fk(robot.mid_configuration(), "torso_lift_link")

    def solve(target: pin.SE3, seed: np.ndarray) -> np.ndarray | None:
        torso_T_target = base_T_torso.actInv(target)
        x, y, z, w = pin.Quaternion(torso_T_target.rotation).coeffs()
        p = torso_T_target.translation
        out = pytracik.ik(solver, np.asarray(seed, dtype=float), p[0], p[1], p[2], x, y, z, w)
        return np.asarray(out[1:]) if out[0] >= 0 else None

    return solve


# --- target sets ---------------------------------------------------------------------------------
def uniform_targets(robot: TiagoModel, n: int, rng: np.random.Generator) -> list[pin.SE3]:
    """FK of configurations uniform within the limits."""
    return [robot.fk(robot.random_configuration(rng)) for _ in range(n)]


def task_targets(robot: TiagoModel, n: int, rng: np.random.Generator) -> list[pin.SE3]:
    """base_T_arm_tool_link of side grasps (hand_grasping_frame poses) in front of the robot at table height."""
    q0 = robot.mid_configuration()
    grasp_T_tool = robot.fk(q0, GRASP_FRAME).actInv(robot.fk(q0))  # both frames ride on arm_7_link
    out = []
    for _ in range(n):
        x, y, z = rng.uniform(0.45, 0.80), rng.uniform(-0.35, 0.45), rng.uniform(0.65, 0.95)
        heading = math.atan2(y, x) + rng.uniform(-0.8, 0.8)
        x_axis = np.array([math.cos(heading), math.sin(heading), 0.0])
        y_axis = np.array([0.0, 0.0, 1.0 if rng.random() < 0.5 else -1.0])
        R = np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])
        out.append(pin.SE3(R, np.array([x, y, z])) * grasp_T_tool)
    return out


def near_limit_targets(robot: TiagoModel, n: int, rng: np.random.Generator) -> list[pin.SE3]:
    """FK of configurations with 2–3 joints within 5 % of a limit (side at random), the rest uniform."""
    lo, span = robot.limits.lower, robot.limits.span
    out = []
    for _ in range(n):
        q = robot.random_configuration(rng)
        for j in rng.choice(robot.nq, size=int(rng.integers(2, 4)), replace=False):
            f = rng.uniform(0.0, 0.05)
            q[j] = lo[j] + span[j] * (f if rng.random() < 0.5 else 1.0 - f)
        out.append(robot.fk(q))
    return out


SETS: dict[str, Callable[[TiagoModel, int, np.random.Generator], list[pin.SE3]]] = {
    "uniform": uniform_targets, "task": task_targets, "near-limit": near_limit_targets}


# --- paths ---------------------------------------------------------------------------------------
def lines(robot: TiagoModel, n: int, rng: np.random.Generator, *, length_m: float = 0.30, step_m: float = 0.01,
          budget_s: float = 0.1) -> list[tuple[np.ndarray, list[pin.SE3]]]:
    """n straight lines (start configuration, targets every step_m) whose every point the improved solver reaches.

    Lines start at an interior configuration (each joint within the inner 96 % of its range) and run in a
    random direction with the start's orientation; a line with an unreachable point is replaced.
    """
    lo, span = robot.limits.lower, robot.limits.span
    out: list[tuple[np.ndarray, list[pin.SE3]]] = []
    while len(out) < n:
        q0 = lo + span * rng.uniform(0.02, 0.98, size=robot.nq)
        start = robot.fk(q0)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        k = int(round(length_m / step_m))
        targets = [pin.SE3(start.rotation, start.translation + d * step_m * i) for i in range(1, k + 1)]
        if all(solve_ik(robot, t, seed=q0, time_budget_s=budget_s).success for t in targets):
            out.append((q0, targets))
    return out


def run_paths(robot: TiagoModel, name: str, paths: list[tuple[np.ndarray, list[pin.SE3]]], solve: Solver,
              check_near: Solver | None = None) -> PathRow:
    """Follow every line, each target seeded with the previous solution."""
    solved = over_small = over_large = 0
    missed: int | None = 0 if check_near is not None else None
    largest = 0.0
    for q0, targets in paths:
        prev, complete = q0, True
        for t in targets:
            q = solve(t, prev)
            if not _ok(robot, q, t):
                complete = False
                break
            step = float(np.max(np.abs(q - prev)))
            largest = max(largest, step)
            if step > STEP_SMALL_RAD:
                over_small += 1
                if check_near is not None:
                    other = check_near(t, prev)
                    if _ok(robot, other, t) and float(np.max(np.abs(other - prev))) <= STEP_SMALL_RAD:
                        missed += 1  # type: ignore[operator]
            over_large += step > STEP_LARGE_RAD
            prev = q
        solved += complete
    return PathRow(name, len(paths), solved, over_small, over_large, largest, missed)


# --- CPU load ------------------------------------------------------------------------------------
def _spin(stop_at: float) -> None:
    x = 0
    while time.time() < stop_at:
        x += 1


def _print_tables(rows: list[Row], path_rows: list[PathRow], header: str) -> None:
    print(header)
    print("| targets | method | n | success | median ms | p95 ms | mean weighted motion | note |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        motion = "–" if r.motion != r.motion else f"{r.motion:.3f}"
        print(f"| {r.targets} | {r.method} | {r.n} | {r.success:.1%} | {r.median_ms:.2f} | {r.p95_ms:.2f} | "
              f"{motion} | {r.note} |")
    by_set: dict[str, dict[str, Row]] = {}
    for r in rows:
        by_set.setdefault(r.targets, {})[r.method] = r
    print("\nRatios, same run (ours / TRAC-IK Speed; motion also / Distance):\n")
    print("| targets | median | p95 | motion / Speed | motion / Distance | success ours − Speed |")
    print("|---|---|---|---|---|---|")
    for label, m in by_set.items():
        ours, speed, dist = m.get("improved (ours)"), m.get("TRAC-IK Speed"), m.get("TRAC-IK Distance")
        if ours is None or speed is None:
            continue
        md = f"{ours.motion / dist.motion:.2f}" if dist is not None else "–"
        print(f"| {label} | {ours.median_ms / speed.median_ms:.2f} | {ours.p95_ms / speed.p95_ms:.2f} | "
              f"{ours.motion / speed.motion:.2f} | {md} | {(ours.success - speed.success) * 100:+.1f} pt |")
    if path_rows:
        print("\nPaths: 1 cm steps along 30 cm lines, each target seeded with the method's previous solution\n")
        print("| method | lines | solved | steps > 0.1 rad | steps > 0.5 rad | largest step rad | "
              "missed near solutions |")
        print("|---|---|---|---|---|---|---|")
        for p in path_rows:
            miss = "–" if p.missed_near is None else str(p.missed_near)
            print(f"| {p.method} | {p.lines} | {p.solved} | {p.steps_over_small} | {p.steps_over_large} | "
                  f"{p.largest_step_rad:.3f} | {miss} |")


def main(argv: list[str] | None = None) -> tuple[list[Row], list[PathRow]]:
    """Run every method on the same targets and lines, print the tables, optionally write JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--targets", type=int, default=300, help="targets per set")
    ap.add_argument("--sets", nargs="*", default=list(SETS), choices=list(SETS))
    ap.add_argument("--seed", type=int, default=0, help="seed of the random target sample")
    ap.add_argument("--budget-ms", type=float, default=20.0, help="wall-clock budget of every method")
    ap.add_argument("--lines", type=int, default=20, help="30 cm lines in the path section (0: none)")
    ap.add_argument("--continuity", type=float, default=STEP_SMALL_RAD, help="ours' max_step on paths (rad)")
    ap.add_argument("--paper-targets", type=int, default=0, help="uniform targets for the slow paper PSO")
    ap.add_argument("--batch", action="store_true", help="add solve_ik_batch on the uniform set")
    ap.add_argument("--cpu-load", type=int, default=0, help="busy processes started beside the bench")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    robot = TiagoModel()
    seed = robot.mid_configuration()
    budget = args.budget_ms / 1e3
    solver_rng = np.random.default_rng(args.seed + 1)
    ours: Solver = lambda t, s: solve_ik(robot, t, seed=s, time_budget_s=budget, rng=solver_rng).q  # noqa: E731
    solve_ik(robot, robot.fk(seed))  # compile / load the kernels before timing
    speed, distance = tracik_solver(robot, "Speed", budget), tracik_solver(robot, "Distance", budget)
    methods: list[tuple[str, Solver, str]] = [
        ("improved (ours)", ours, f"{args.budget_ms:g} ms budget"),
        ("TRAC-IK Speed", speed, f"pytracik, {args.budget_ms:g} ms timeout"),
        ("TRAC-IK Distance", distance, f"pytracik, {args.budget_ms:g} ms timeout")]

    stop_at = time.time() + 3600
    spinners = [mp.Process(target=_spin, args=(stop_at,), daemon=True) for _ in range(args.cpu_load)]
    for p in spinners:
        p.start()
    rows: list[Row] = []
    path_rows: list[PathRow] = []
    try:
        for k, label in enumerate(args.sets):
            targets = SETS[label](robot, args.targets, np.random.default_rng(args.seed + 10 * k))
            for name, solve, note in methods:
                rows.append(_run(robot, label, name, targets, seed, solve, note))
                r = rows[-1]
                print(f"  {label} {name}: {r.success:.1%} {r.median_ms:.2f}/{r.p95_ms:.2f} ms motion {r.motion:.3f}",
                      file=sys.stderr, flush=True)
            if label == "uniform" and args.batch:
                t0 = time.perf_counter()
                res = solve_ik_batch(robot, targets, seed=seed, time_budget_s=budget, rng=solver_rng)
                per = (time.perf_counter() - t0) / len(targets) * 1e3
                good = [r.q for r, t in zip(res, targets) if _ok(robot, r.q, t)]
                motion = float(np.mean([robot.motion_cost(q, seed) for q in good])) if good else float("nan")
                rows.append(Row(label, "improved, solve_ik_batch", len(good) / len(targets), per, per, motion,
                                len(targets), "one call for all targets; ms per target", per))
            if label == "uniform" and args.paper_targets > 0:
                subset = targets[: args.paper_targets]
                rows.append(_run(robot, label, "paper PSO", subset, seed,
                                 lambda t, s: solve_ik(robot, t, method="paper", seed=s, rng=solver_rng).q,
                                 "50 particles, T = 300; ignores the budget"))
        if args.lines > 0:
            paths = lines(robot, args.lines, np.random.default_rng(args.seed + 100))
            follow: Solver = lambda t, s: solve_ik(robot, t, seed=s, time_budget_s=budget, rng=solver_rng,  # noqa: E731
                                                   continuity=args.continuity).q
            path_rows.append(run_paths(robot, f"improved, continuity={args.continuity:g}", paths, follow, distance))
            path_rows.append(run_paths(robot, "improved, no continuity", paths, ours))
            path_rows.append(run_paths(robot, "TRAC-IK Speed", paths, speed))
            path_rows.append(run_paths(robot, "TRAC-IK Distance", paths, distance))
    finally:
        for p in spinners:
            p.terminate()
            p.join()
    header = (f"\nIK bench: {args.targets} targets per set (--seed {args.seed}), seed = mid-range, success = FK error "
              f"≤ 1 mm and ≤ 0.01 rad; {os.cpu_count()} CPUs, load average "
              f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}, {args.cpu_load} busy processes started beside\n")
    _print_tables(rows, path_rows, header)
    if args.json:
        # A method with no success has no motion figure: null, not NaN (which is not JSON).
        def clean(d: dict) -> dict:
            return {k: (None if isinstance(v, float) and v != v else v) for k, v in d.items()}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"cpu_load": args.cpu_load, "load_average": os.getloadavg(),
                                         "rows": [clean(r.__dict__) for r in rows],
                                         "paths": [clean(p.__dict__) for p in path_rows]}, indent=2, allow_nan=False))
    return rows, path_rows


if __name__ == "__main__":
    main()
