"""Virtual–real consistency of an executed job: commanded against reported joint trajectories (RMS and
maximum error per joint, time lag), base goals against the final reported (AMCL-anchored) pose, and the
twin's robot state against the robot's (latency distribution, maximum divergence)."""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import Any

from .commands import TRAJECTORY_KINDS, Command, Sample

LAG_STEP_S = 0.01
MAX_LAG_S = 0.5
# What the report calls consistent (the sim and the bridge on one machine meet these with a margin)
TOLERANCES = {"joint_rms_rad": 0.05, "joint_max_rad": 0.15, "lag_s": 0.25, "base_position_m": 0.05,
              "base_yaw_rad": 0.05, "latency_p99_s": 0.1}


def _interp(times: Sequence[float], values: Sequence[float], t: float) -> float:
    i = bisect.bisect_right(times, t)
    if i == 0:
        return values[0]
    if i >= len(times):
        return values[-1]
    t0, t1 = times[i - 1], times[i]
    f = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
    return values[i - 1] + f * (values[i] - values[i - 1])


def _percentile(xs: Sequence[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]


def trajectory_errors(c: Command, samples: Sequence[Sample]) -> dict[str, Any] | None:
    """RMS / max error per joint of the reported against the commanded trajectory, at the best time lag."""
    if c.sent_at is None:
        return None
    names = c.body["trajectory"]["joint_names"]
    have = [s for s in samples if all(n in s.joints for n in names)]
    before = [s for s in have if s.time <= c.sent_at]
    run = [s for s in have if c.sent_at < s.time and (c.finished_at is None or s.time <= c.finished_at)]
    if not before or len(run) < 2:
        return None
    t = c.body["trajectory"]
    start = [before[-1].joints[n] for n in names]  # where the joints were when the command went out
    knots = [0.0] + [p["time_from_start"] for p in t["points"]]
    per_joint = {n: [start[j]] + [p["positions"][j] for p in t["points"]] for j, n in enumerate(names)}
    best: tuple[float, float] | None = None
    for k in range(int(MAX_LAG_S / LAG_STEP_S) + 1):
        lag = k * LAG_STEP_S
        sq = sum((s.joints[n] - _interp(knots, per_joint[n], s.time - c.sent_at - lag)) ** 2 for s in run for n in names)
        if best is None or sq < best[1] - 1e-12:
            best = (lag, sq)
    lag = best[0]  # type: ignore[index]
    joints = {}
    for n in names:
        errs = [abs(s.joints[n] - _interp(knots, per_joint[n], s.time - c.sent_at - lag)) for s in run]
        joints[n] = {"rms": math.sqrt(sum(e * e for e in errs) / len(errs)), "max": max(errs)}
    return {"command": c.id, "kind": c.kind, "samples": len(run), "lag_s": lag, "joints": joints}


def base_error(c: Command) -> dict[str, Any] | None:
    """The base goal against the final reported pose."""
    if c.final is None:
        return None
    g = c.body["goal"]
    x, y, yaw = c.final.base
    return {"command": c.id, "goal": g, "final": {"x": x, "y": y, "yaw": yaw},
            "position_error_m": math.hypot(x - g["x"], y - g["y"]),
            "yaw_error_rad": abs(math.atan2(math.sin(yaw - g["yaw"]), math.cos(yaw - g["yaw"])))}


def twin_vs_robot(samples: Sequence[Sample]) -> dict[str, Any] | None:
    """Latency (twin receipt − robot stamp) distribution, and the largest joint divergence: how far the robot
    had moved on (by its own later reports) by the time the twin held each state."""
    if not samples:
        return None
    lat = [s.received - s.time for s in samples]
    times = [s.time for s in samples]
    worst, worst_joint = 0.0, None
    for i, s in enumerate(samples):
        k = bisect.bisect_right(times, s.received) - 1  # the robot's own state when the twin got sample i
        if k <= i:
            continue
        later = samples[k]
        for n, v in s.joints.items():
            d = abs(later.joints.get(n, v) - v)
            if d > worst:
                worst, worst_joint = d, n
    return {"samples": len(samples), "latency_s": {"p50": _percentile(lat, 0.5), "p95": _percentile(lat, 0.95),
                                                   "p99": _percentile(lat, 0.99), "max": max(lat)},
            "max_divergence_rad": worst, "max_divergence_joint": worst_joint}


def consistency(commands: Sequence[Command], samples: Sequence[Sample]) -> dict[str, Any]:
    """The report over a job's commands and the states observed while it ran, checked against TOLERANCES."""
    trajectories = [r for c in commands if c.kind in TRAJECTORY_KINDS
                    for r in [trajectory_errors(c, samples)] if r is not None]
    bases = [r for c in commands if c.kind == "move_base" for r in [base_error(c)] if r is not None]
    twin = twin_vs_robot(samples)
    fails = []
    for r in trajectories:
        for n, e in r["joints"].items():
            if e["rms"] > TOLERANCES["joint_rms_rad"] or e["max"] > TOLERANCES["joint_max_rad"]:
                fails.append(f"{r['command']} {n}: rms {e['rms']:.3f}, max {e['max']:.3f} rad")
        if r["lag_s"] > TOLERANCES["lag_s"]:
            fails.append(f"{r['command']}: lag {r['lag_s']:.2f} s")
    for r in bases:
        if r["position_error_m"] > TOLERANCES["base_position_m"] or r["yaw_error_rad"] > TOLERANCES["base_yaw_rad"]:
            fails.append(f"{r['command']}: base {r['position_error_m']:.3f} m, {r['yaw_error_rad']:.3f} rad off the goal")
    if twin is not None and twin["latency_s"]["p99"] > TOLERANCES["latency_p99_s"]:
        fails.append(f"twin latency p99 {twin['latency_s']['p99'] * 1000:.0f} ms")
    return {"tolerances": TOLERANCES, "within_tolerance": not fails and bool(samples), "violations": fails,
            "trajectories": trajectories, "base": bases, "twin_vs_robot": twin}
