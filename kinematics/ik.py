"""Inverse kinematics entry points: one target (`solve_ik`) or many at once (`solve_ik_batch`)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
import pinocchio as pin

from kinematics.chain import SerialChain
from kinematics.errors import InvalidArgumentError, InvalidTargetError
from kinematics.lm import ChainArrays, LMOutcome, LMSettings, refine, refine_batch
from kinematics.pso import PaperSettings, SwarmSettings, improved_swarm, paper_pso
from kinematics.robot import TiagoModel

Method = Literal["improved", "paper", "lm"]
Status = Literal["success", "unreachable"]
METHODS: tuple[str, ...] = ("improved", "paper", "lm")
# Restart clouds of the improved solver widen from near the seed (small motion) to uniform (coverage).
RESTART_SPREADS: tuple[float, ...] = (0.1, 0.2, 0.35, 1.0)
DEFAULT_TIME_BUDGET_S = 0.05


@dataclass(frozen=True)
class IKResult:
    """One IK answer: joint vector, honest status, FK-verified errors, work done."""

    q: np.ndarray
    status: Status
    pos_error_m: float
    rot_error_rad: float
    iterations: int
    time_s: float
    method: str = "improved"

    @property
    def success(self) -> bool:
        """True when the pose error is within tolerance."""
        return self.status == "success"


def validate_target(target: pin.SE3 | np.ndarray, *, orthonormal_tol: float = 1e-6) -> pin.SE3:
    """The target as a pin.SE3; InvalidTargetError if not 4x4/SE3, not finite, or its rotation is not a proper rotation."""
    if isinstance(target, pin.SE3):
        R, p = np.asarray(target.rotation), np.asarray(target.translation)
    else:
        try:
            matrix = np.asarray(target, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidTargetError(f"target is not a numeric 4x4 matrix: {exc}") from exc
        if matrix.shape != (4, 4):
            raise InvalidTargetError(f"target must be a pin.SE3 or a 4x4 matrix, got shape {matrix.shape}")
        if not np.all(np.isfinite(matrix)):
            raise InvalidTargetError("target contains NaN or inf")
        if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0]):
            raise InvalidTargetError(f"target's last row must be [0 0 0 1], got {matrix[3]}")
        R, p = matrix[:3, :3], matrix[:3, 3]
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
        raise InvalidTargetError("target contains NaN or inf")
    deviation = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if deviation > orthonormal_tol or np.linalg.det(R) < 0.0:
        raise InvalidTargetError(
            f"target rotation is not orthonormal with det +1 (max |RᵀR − I| = {deviation:.2e})"
        )
    return pin.SE3(R.copy(), p.copy())


@dataclass
class _Problem:
    robot: TiagoModel
    frame_id: int
    chain: SerialChain
    arrays: ChainArrays
    seed: np.ndarray
    weights_sq: np.ndarray
    tol_pos: float
    tol_rot: float


def _problem(robot: TiagoModel, frame: str | None, seed: np.ndarray | None, tol_pos: float, tol_rot: float) -> _Problem:
    if not (tol_pos > 0 and tol_rot > 0 and math.isfinite(tol_pos) and math.isfinite(tol_rot)):
        raise InvalidArgumentError("tolerances must be positive and finite")
    frame = robot.tool_frame if frame is None else frame
    fid = robot.frame_id(frame)
    chain = robot.chain if fid == robot.tool_frame_id else \
        robot.cached(f"ik.chain:{fid}", lambda r: SerialChain.from_model(r.model, fid))
    if chain.n != robot.nq:
        raise InvalidArgumentError(f"frame {frame!r} is not moved by every chain joint; IK needs the arm's end")
    q_seed = robot.mid_configuration() if seed is None else robot.check_configuration(seed, within_limits=False)
    q_seed = robot.limits.clip(q_seed)
    arrays = robot.cached(f"ik.arrays:{fid}", lambda r: ChainArrays.of(chain))
    return _Problem(robot, fid, chain, arrays, q_seed, robot.motion_weights**2, tol_pos, tol_rot)


def _verify(pb: _Problem, target: pin.SE3, q: np.ndarray) -> tuple[float, float]:
    """Position (m) and rotation (rad) error of q by an independent Pinocchio FK."""
    M = pb.robot.fk(q, pb.robot.model.frames[pb.frame_id].name)
    pos = float(np.linalg.norm(M.translation - target.translation))
    rot = float(np.linalg.norm(pin.log3(target.rotation @ M.rotation.T)))
    return pos, rot


def _result(pb: _Problem, target: pin.SE3, q: np.ndarray, iterations: int, t0: float, method: str) -> IKResult:
    q = pb.robot.limits.clip(q)  # limits are a hard guarantee, whatever the solver did
    pos, rot = _verify(pb, target, q)
    status: Status = "success" if pos <= pb.tol_pos and rot <= pb.tol_rot else "unreachable"
    return IKResult(q, status, pos, rot, iterations, time.perf_counter() - t0, method)


def _better(a: LMOutcome | None, b: LMOutcome, key) -> bool:  # type: ignore[no-untyped-def]
    """True if b beats a lexicographically: inside beats outside; then lower key (motion); else lower error."""
    if a is None:
        return True
    if a.inside != b.inside:
        return b.inside
    if b.inside:
        return key(b) < key(a)
    return b.pos_error + 0.1 * b.rot_error < a.pos_error + 0.1 * a.rot_error


# Restart clouds in path-following mode stay close to the previous solution.
CONTINUITY_SPREADS: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2, 1.0)


def _solve_improved(pb: _Problem, target: pin.SE3, rng: np.random.Generator, deadline: float,
                    extra_restarts: int, motion_threshold: float, lm: LMSettings, swarm: SwarmSettings,
                    continuity: float | None, max_restarts: int | None) -> tuple[np.ndarray, int]:
    """LM from the seed, then swarm-scored restart rounds until an acceptable solution or the deadline.

    Default: acceptable = inside tolerance; a success whose weighted motion exceeds motion_threshold
    gets extra_restarts more rounds and the least motion wins. With continuity (rad): the motion is the
    plain ‖q − seed‖² (the null-space descent pulls every joint alike), and a solution is accepted only
    if no joint moves more than continuity from the seed; otherwise the search continues (clouds close
    to the seed first) and the smallest largest-joint-step found wins.
    """
    robot = pb.robot
    lo, hi = robot.limits.lower, robot.limits.upper
    R_t, p_t = np.ascontiguousarray(target.rotation), np.ascontiguousarray(target.translation)
    weights_sq = pb.weights_sq if continuity is None else np.ones_like(pb.weights_sq)
    spreads = RESTART_SPREADS if continuity is None else CONTINUITY_SPREADS

    def run(q0: np.ndarray) -> LMOutcome:
        return refine(pb.arrays, R_t, p_t, q0, pb.seed, weights_sq, lo, hi, pb.tol_pos, pb.tol_rot, lm)

    if continuity is None:
        def key(o: LMOutcome) -> float:
            return o.flex

        def done(o: LMOutcome) -> bool:
            return o.flex <= motion_threshold
    else:
        def key(o: LMOutcome) -> float:
            return float(np.max(np.abs(o.q - pb.seed)))

        def done(o: LMOutcome) -> bool:
            return key(o) <= continuity

    best = run(pb.seed)
    iterations = best.iterations
    if continuity is not None and not (best.inside and done(best)):
        # continuation: follow the solution branch of the seed through intermediate targets
        tracked, its = _continuation(pb, target, lo, hi, weights_sq, lm)
        iterations += its
        if _better(best, tracked, key):
            best = tracked
    restart, after_success = 0, 0
    while time.perf_counter() < deadline and (max_restarts is None or restart < max_restarts):
        if best.inside:
            if done(best) or (continuity is None and after_success >= extra_restarts):
                break
            after_success += 1
        spread = spreads[min(restart, len(spreads) - 1)]
        for q0 in improved_swarm(pb.arrays, target, pb.seed, lo, hi, weights_sq, pb.tol_pos, pb.tol_rot, spread,
                                 rng, swarm):
            out = run(q0)
            iterations += out.iterations
            if _better(best, out, key):
                best = out
            if time.perf_counter() >= deadline or (best.inside and after_success == 0 and
                                                    (continuity is None or done(best))):
                break
        restart += 1
    return best.q, iterations


CONTINUATION_STEPS = 4


def _continuation(pb: _Problem, target: pin.SE3, lo: np.ndarray, hi: np.ndarray, weights_sq: np.ndarray,
                  lm: LMSettings) -> tuple[LMOutcome, int]:
    """LM through CONTINUATION_STEPS targets on the geodesic from the seed's pose to the target, each from the last."""
    start = pb.robot.fk(pb.seed, pb.robot.model.frames[pb.frame_id].name)
    turn = pin.log3(target.rotation @ start.rotation.T)
    q, iterations, out = pb.seed, 0, None
    for k in range(1, CONTINUATION_STEPS + 1):
        f = k / CONTINUATION_STEPS
        R = np.ascontiguousarray(pin.exp3(f * turn) @ start.rotation)
        p = np.ascontiguousarray(start.translation + f * (target.translation - start.translation))
        out = refine(pb.arrays, R, p, q, pb.seed, weights_sq, lo, hi, pb.tol_pos, pb.tol_rot, lm)
        iterations += out.iterations
        q = out.q
    return out, iterations  # type: ignore[return-value]


def _solve_lm_restarts(pb: _Problem, target: pin.SE3, rng: np.random.Generator, deadline: float) -> tuple[np.ndarray, int]:
    """Pinocchio's textbook IK (log6 error, dt 1, damping 1e-6) from the seed, then uniform random restarts."""
    robot = pb.robot
    with robot.lock:  # the model's shared scratch data
        return _lm_restarts(pb, target, rng, deadline, robot.model, robot.data)


def _lm_restarts(pb: _Problem, target: pin.SE3, rng: np.random.Generator, deadline: float, model: pin.Model,
                 data: pin.Data) -> tuple[np.ndarray, int]:
    fid = pb.frame_id
    lo, hi = pb.robot.limits.lower, pb.robot.limits.upper
    q = pb.seed.copy()
    best_q, best_err = q.copy(), math.inf
    iterations = 0
    damp = 1e-6
    while True:
        for _ in range(100):
            iterations += 1
            pin.forwardKinematics(model, data, q)
            M = pin.updateFramePlacement(model, data, fid)
            iMd = M.actInv(target)
            err = pin.log6(iMd).vector
            pos, rot = float(np.linalg.norm(iMd.translation)), float(np.linalg.norm(err[3:]))
            score = pos + 0.1 * rot
            if score < best_err:
                best_q, best_err = q.copy(), score
            if pos < 0.5 * pb.tol_pos and rot < 0.5 * pb.tol_rot:
                return q, iterations
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
            J = -pin.Jlog6(iMd.inverse()) @ J
            v = -J.T @ np.linalg.solve(J @ J.T + damp * np.eye(6), err)
            q = np.clip(q + v, lo, hi)
        if time.perf_counter() >= deadline:
            return best_q, iterations
        q = rng.uniform(lo, hi)


def solve_ik(
    robot: TiagoModel,
    target: pin.SE3 | np.ndarray,
    *,
    method: Method = "improved",
    seed: np.ndarray | None = None,
    frame: str | None = None,
    world_T_base: pin.SE3 | np.ndarray | None = None,
    tol_pos: float = 1e-3,
    tol_rot: float = 0.01,
    time_budget_s: float = DEFAULT_TIME_BUDGET_S,
    rng: np.random.Generator | None = None,
    extra_restarts: int = 1,
    motion_threshold: float = 1.5,
    paper_settings: PaperSettings = PaperSettings(),
    lm_settings: LMSettings = LMSettings(),
    swarm_settings: SwarmSettings = SwarmSettings(),
    continuity: float | None = None,
    max_restarts: int | None = None,
) -> IKResult:
    """Joint vector placing `frame` (default arm_tool_link) at `target`, with FK-verified status and errors.

    target: base_T_target (pin.SE3 or 4x4), or world_T_target when world_T_base is given.
    method: "improved" (default: LM from the seed with null-space flexibility, then swarm-seeded LM
    restarts until success or time_budget_s), "paper" (the paper's PSO, ignores the budget), or "lm"
    (Pinocchio LM with uniform random restarts, a baseline). seed: the current arm configuration
    (default: middle of the ranges); joint motion Σ[ω_k(θ_k−seed_k)]² is minimised among solutions.
    extra_restarts: restart rounds spent after a success whose motion exceeds motion_threshold, looking
    for a solution that moves the joints less (the best by motion wins).
    continuity: path-following mode (rad; improved method only): with seed = the previous solution,
    prefer the nearest solution: LM from the seed, then LM through intermediate targets from the seed's
    pose (continuation, following the seed's solution branch), then restarts near the seed; accept only
    a solution whose every joint is within continuity of the seed (searching until time_budget_s
    otherwise) and return the one with the smallest largest joint step.
    rng: restart randomness (default: a fresh generator seeded with 0, so results are reproducible).
    max_restarts: at most this many restart rounds (with a generous time_budget_s the answer then does
    not depend on the machine's load: what a planner that must give the same verdict every time uses).
    Raises InvalidTargetError / UnknownFrameError / InvalidConfigurationError / InvalidArgumentError on
    bad input; an unreachable target returns status "unreachable" with the best pose found.
    """
    t0 = time.perf_counter()
    if method not in METHODS:
        raise InvalidArgumentError(f"unknown IK method {method!r}; expected one of {METHODS}")
    base_T_target = validate_target(target)
    if world_T_base is not None:
        base_T_target = validate_target(world_T_base).actInv(base_T_target)
    if not (time_budget_s > 0 and math.isfinite(time_budget_s)):
        raise InvalidArgumentError("time_budget_s must be positive and finite")
    if continuity is not None and not (continuity > 0 and math.isfinite(continuity)):
        raise InvalidArgumentError("continuity must be a positive, finite joint step (rad)")
    if max_restarts is not None and not (isinstance(max_restarts, int) and max_restarts >= 0):
        raise InvalidArgumentError("max_restarts must be a non-negative integer")
    if continuity is not None and method != "improved":
        raise InvalidArgumentError("continuity is an option of the improved method")
    pb = _problem(robot, frame, seed, tol_pos, tol_rot)
    rng = np.random.default_rng(0) if rng is None else rng
    deadline = t0 + time_budget_s
    if method == "improved":
        q, iterations = _solve_improved(pb, base_T_target, rng, deadline, extra_restarts, motion_threshold, lm_settings,
                                       swarm_settings, continuity, max_restarts)
    elif method == "lm":
        q, iterations = _solve_lm_restarts(pb, base_T_target, rng, deadline)
    else:
        swarm = paper_pso(pb.chain, base_T_target, pb.seed, robot.limits.lower, robot.limits.upper,
                          robot.motion_weights, rng, paper_settings)
        q, iterations = swarm.q, swarm.iterations
    return _result(pb, base_T_target, q, iterations, t0, method)


def solve_ik_batch(
    robot: TiagoModel,
    targets: Sequence[pin.SE3 | np.ndarray],
    *,
    seed: np.ndarray | None = None,
    frame: str | None = None,
    world_T_base: pin.SE3 | np.ndarray | None = None,
    tol_pos: float = 1e-3,
    tol_rot: float = 0.01,
    time_budget_s: float = DEFAULT_TIME_BUDGET_S,
    rng: np.random.Generator | None = None,
    lm_settings: LMSettings = LMSettings(),
    restart_misses: bool = True,
) -> list[IKResult]:
    """Improved IK for many targets: one vectorised LM pass over all of them, then `solve_ik` restarts for the misses.

    Same arguments and result per target as `solve_ik(method="improved")`; time_budget_s applies per
    missed target. Each result's time_s is its share of the vectorised pass plus its own restarts.
    restart_misses=False skips the restarts (a cheap screen: a miss is "unreachable" from the seed only).
    """
    t0 = time.perf_counter()
    poses = [validate_target(t) for t in targets]
    if world_T_base is not None:
        w_T_b = validate_target(world_T_base)
        poses = [w_T_b.actInv(p) for p in poses]
    pb = _problem(robot, frame, seed, tol_pos, tol_rot)
    rng = np.random.default_rng(0) if rng is None else rng
    n = len(poses)
    if n == 0:
        return []
    R_t = np.array([p.rotation for p in poses])
    p_t = np.array([p.translation for p in poses])
    seeds = np.broadcast_to(pb.seed, (n, robot.nq))
    out = refine_batch(pb.arrays, R_t, p_t, seeds, seeds, pb.weights_sq, robot.limits.lower,
                       robot.limits.upper, tol_pos, tol_rot, lm_settings)
    shared = (time.perf_counter() - t0) / n
    results: list[IKResult] = []
    for i, pose in enumerate(poses):
        if out.inside[i] and out.pos_error[i] <= tol_pos and out.rot_error[i] <= tol_rot:
            ti = time.perf_counter()
            res = _result(pb, pose, out.Q[i], int(out.iterations[i]), ti, "improved")
            results.append(IKResult(res.q, res.status, res.pos_error_m, res.rot_error_rad, res.iterations,
                                    shared + res.time_s, "improved"))
        elif not restart_misses:
            ti = time.perf_counter()
            res = _result(pb, pose, out.Q[i], int(out.iterations[i]), ti, "improved")
            results.append(IKResult(res.q, res.status, res.pos_error_m, res.rot_error_rad, res.iterations,
                                    shared + res.time_s, "improved"))
        else:
            res = solve_ik(robot, pose, seed=pb.seed, frame=frame, tol_pos=tol_pos, tol_rot=tol_rot,
                           time_budget_s=time_budget_s, rng=rng, lm_settings=lm_settings)
            results.append(IKResult(res.q, res.status, res.pos_error_m, res.rot_error_rad,
                                    res.iterations + int(out.iterations[i]), shared + res.time_s, "improved"))
    return results
