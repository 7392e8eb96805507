"""Rerun bench (issue 6): log the whole paper-lab twin plus a 1,000-frame arm trajectory to a file; target ≤ 1 s.

Counted: building the robot's Rerun geometry (mesh files read), logging it (visual + collision, static),
the blueprint, every object's box, label, the relation arrows, the semantic map, the robot at its base
pose, then a 1,000-frame quintic arm trajectory (link transforms, end-effector path, joint series, all
through send_columns), and flushing the file. Not counted: loading the TIAGo Pinocchio model and the
knowledge base (setup). Median of --repeat runs.

    python bench/rerun.py --frames 1000 --repeat 5 --json bench_rerun.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# This file is named rerun.py: drop its own folder from the path so `import rerun` finds the SDK.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

from kinematics.robot import TiagoModel, world_T_base  # noqa: E402
from kinematics.trajectory import quintic_trajectory  # noqa: E402
from semantic_twin.viz import paths  # noqa: E402
from semantic_twin.viz.blueprint import twin_blueprint  # noqa: E402
from semantic_twin.app.demo import new_recording  # noqa: E402
from semantic_twin.viz.physical import log_planned_path, send_ee_path, send_joint_series  # noqa: E402
from semantic_twin.viz.robot import RobotView  # noqa: E402
from semantic_twin.viz.scene import SceneLog  # noqa: E402
from semantic_twin.world import World  # noqa: E402

TARGET_S = 1.0


def one_run(robot: TiagoModel, objects, label: str | None, traj, base, out: Path) -> dict[str, float]:
    phases: dict[str, float] = {}
    t0 = time.perf_counter()

    def mark(name: str) -> None:
        nonlocal t0
        now = time.perf_counter()
        phases[name] = now - t0
        t0 = now

    rec = new_recording()
    rec.save(str(out))
    rec.send_blueprint(twin_blueprint())
    view = RobotView(robot)
    mark("robot geometry built (mesh files read)")
    paths.set_time(rec, 0.0)
    view.log_geometry(rec)
    mark("robot geometry logged (static)")
    SceneLog(objects, label).log_all(rec)
    mark("objects, labels, relations, map")
    q_rest = view.full_configuration(traj.positions[0])
    view.log_pose(rec, q_rest, base)
    mark("robot pose at t=0")
    q_full = np.array([view.full_configuration(q) for q in traj.positions])
    times = 1.0 + traj.times
    ee = view.frame_positions(q_full, base, "hand_grasping_frame")
    log_planned_path(rec, "bench", ee)
    sent = view.send_motion(rec, times, q_full, base)
    send_ee_path(rec, times, ee)
    send_joint_series(rec, times, traj.joint_names, traj.positions)
    mark(f"{len(traj)}-frame trajectory (FK + send_columns)")
    rec.flush()
    rec.disconnect()
    mark("flush + close file")
    phases["transforms sent"] = float(sent)
    return phases


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args(argv)

    t = time.perf_counter()
    robot = TiagoModel()
    world = World.open(None)
    home = world.load_bundled_scene("paper_lab")
    objects = world.objects(home)
    me = world.get(home, "tiago")
    base = world_T_base(me.pose.x, me.pose.y, me.pose.yaw)
    lo, hi = robot.limits.lower, robot.limits.upper
    q0, q1 = robot.mid_configuration(), lo + 0.8 * (hi - lo)
    traj = quintic_trajectory(robot, q0, q1, rate_hz=100.0, velocity_scale=1.0)
    rate = (args.frames - 1) / traj.duration
    traj = quintic_trajectory(robot, q0, q1, rate_hz=rate)
    setup = time.perf_counter() - t
    runs, sizes = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            out = Path(tmp) / f"bench{i}.rrd"
            runs.append(one_run(robot, objects, world.home_label(home), traj, base, out))
            sizes.append(out.stat().st_size)
    world.close()
    names = [k for k in runs[0] if k != "transforms sent"]
    median = {k: statistics.median(r[k] for r in runs) for k in names}
    totals = [sum(r[k] for k in names) for r in runs]
    total = statistics.median(totals)
    print(f"Rerun bench: paper lab ({len(objects)} objects) + {len(traj)}-frame arm trajectory, "
          f"median of {args.repeat} runs (setup, not counted: {setup:.2f} s; rate {rate:.0f} Hz)")
    width = max(len(k) for k in names)
    print(f"{'phase'.ljust(width)}  median ms")
    print(f"{'-' * width}  ---------")
    for k in names:
        print(f"{k.ljust(width)}  {1000 * median[k]:9.1f}")
    print(f"{'TOTAL'.ljust(width)}  {1000 * total:9.1f}   (target ≤ {1000 * TARGET_S:.0f} ms: "
          f"{'PASS' if total <= TARGET_S else 'FAIL'}; worst run {1000 * max(totals):.1f} ms)")
    print(f"file {statistics.median(sizes) / 1e6:.1f} MB, {int(runs[0]['transforms sent'])} link transforms sent "
          "for the trajectory")
    if args.json:
        args.json.write_text(json.dumps({
            "frames": len(traj), "objects": len(objects), "repeat": args.repeat, "setup_s": setup,
            "phases_median_s": median, "total_median_s": total, "total_runs_s": totals,
            "target_s": TARGET_S, "pass": total <= TARGET_S, "file_bytes": statistics.median(sizes),
            "transforms_sent": int(runs[0]["transforms sent"]),
        }, indent=2))
    return 0 if total <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
