"""Particle-swarm IK: the paper's algorithm verbatim and the improved, lexicographic, vectorised swarm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kinematics.chain import SerialChain
from kinematics.lm import ChainArrays, score

PAPER_PARTICLES = 50
PAPER_W = (0.9, 0.4)  # Ws, We: the paper's values
PAPER_C1 = (1.5, 2.5)  # the paper's values
# ASSUMPTION about the paper: it gives C2's schedule only as "the opposite of C1"; we read that as
# C2 from 2.5 down to 1.5 (the usual time-varying-acceleration PSO pairing).
PAPER_C2 = (2.5, 1.5)


def schedule(t: float, T: float, start: float, end: float) -> float:
    """The paper's quadratic schedule (start−end)(t/T)² + (end−start)(2t/T) + start: start at t=0, end at t=T.

    paper_pso evaluates it at t = 1 … T (iteration t of T), so the last iteration uses the end value.
    """
    x = t / T
    return (start - end) * x * x + (end - start) * 2.0 * x + start


def inertia_weight(t: float, T: float) -> float:
    """W(t) with Ws = 0.9, We = 0.4."""
    return schedule(t, T, *PAPER_W)


def cognitive_coefficient(t: float, T: float) -> float:
    """C1(t), from 1.5 to 2.5."""
    return schedule(t, T, *PAPER_C1)


def social_coefficient(t: float, T: float) -> float:
    """C2(t), from 2.5 to 1.5 (an assumption about the paper, see PAPER_C2)."""
    return schedule(t, T, *PAPER_C2)


def quaternion_angle(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """E_O = 2·acos(|⟨q_a, q_b⟩|) for unit quaternions (..., 4); |·| because q and −q are the same rotation."""
    dot = np.abs(np.sum(q_a * q_b, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def rotations_to_quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (N, 3, 3)."""
    return np.array([pin.Quaternion(r).coeffs() for r in R])


def paper_fitness(
    positions: np.ndarray,
    quaternions: np.ndarray,
    Q: np.ndarray,
    p_target: np.ndarray,
    quat_target: np.ndarray,
    q_previous: np.ndarray,
    weights: np.ndarray,
    w_pos: float,
) -> np.ndarray:
    """f = ωP·E_P + ωO·E_O + Σ[ω_k(θ_k − θ_k,prev)]² with ωO = 1 − ωP, per particle."""
    e_p = np.linalg.norm(positions - p_target, axis=-1)
    e_o = quaternion_angle(quaternions, quat_target)
    motion = np.sum((weights * (Q - q_previous)) ** 2, axis=-1)
    return w_pos * e_p + (1.0 - w_pos) * e_o + motion


@dataclass(frozen=True)
class PaperSettings:
    """The paper's swarm; the fields it leaves open carry our documented choices.

    - iterations T = 300 (the paper gives none; success is ~1 % for T in 100..1000, see the notes).
    - velocity clamp |v_k| ≤ 0.2 · range_k (the paper gives none; without one particles fly to the limits).
    - initialisation: positions uniform within the joint limits, velocities zero.
    - positions leaving the limits are clamped and that velocity component is zeroed.
    - ωP ~ U(0, 1) is drawn once per solve, so that pBest/gBest compare values of one fitness.
    - θ(j−1) is the seed (the arm's current configuration).
    - r1, r2 ~ U(0, 1) are drawn afresh every iteration for every particle and every joint (arrays of
      shape (particles, joints)), not one scalar per iteration or per particle.
    - iterations are numbered t = 1 … T, so W, C1 and C2 reach their end values at t = T.
    - C2 runs from 2.5 to 1.5: an assumption (PAPER_C2).
    """

    particles: int = PAPER_PARTICLES
    iterations: int = 300
    velocity_clamp_fraction: float = 0.2


@dataclass
class SwarmResult:
    """Best particle of a swarm run and how many iterations it took."""

    q: np.ndarray
    fitness: float
    iterations: int


def paper_pso(
    chain: SerialChain,
    base_T_target: pin.SE3,
    seed: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    weights: np.ndarray,
    rng: np.random.Generator,
    settings: PaperSettings = PaperSettings(),
) -> SwarmResult:
    """The paper's adaptive PSO on its literal fitness; returns gBest."""
    n, dof = settings.particles, len(seed)
    T = settings.iterations
    v_max = settings.velocity_clamp_fraction * (upper - lower)
    p_t = base_T_target.translation
    quat_t = pin.Quaternion(base_T_target.rotation).coeffs()
    w_pos = float(rng.uniform(0.0, 1.0))

    def fitness(Q: np.ndarray) -> np.ndarray:
        R, p = chain.forward(Q)
        return paper_fitness(p, rotations_to_quaternions(R), Q, p_t, quat_t, seed, weights, w_pos)

    X = rng.uniform(lower, upper, size=(n, dof))
    V = np.zeros((n, dof))
    f = fitness(X)
    p_best, p_best_f = X.copy(), f.copy()
    g = int(np.argmin(f))
    g_best, g_best_f = X[g].copy(), float(f[g])
    for t in range(1, T + 1):  # t = T is the last iteration: the schedules end at their end values
        W, C1, C2 = inertia_weight(t, T), cognitive_coefficient(t, T), social_coefficient(t, T)
        r1, r2 = rng.random((n, dof)), rng.random((n, dof))  # per particle and per joint
        V = W * V + C1 * r1 * (p_best - X) + C2 * r2 * (g_best - X)
        V = np.clip(V, -v_max, v_max)
        X = X + V
        clipped = (X < lower) | (X > upper)
        X = np.clip(X, lower, upper)
        V[clipped] = 0.0
        f = fitness(X)
        improved = f < p_best_f
        p_best[improved], p_best_f[improved] = X[improved], f[improved]
        g = int(np.argmin(p_best_f))
        if p_best_f[g] < g_best_f:
            g_best, g_best_f = p_best[g].copy(), float(p_best_f[g])
    return SwarmResult(g_best, g_best_f, T)


def lexicographic_cost(
    pos_error: np.ndarray,
    rot_error: np.ndarray,
    motion: np.ndarray,
    tol_pos: float,
    tol_rot: float,
) -> np.ndarray:
    """Cost < 1 for every pose within tolerance (motion/(1+motion)), ≥ 1 otherwise (1 + normalised error)."""
    inside = (pos_error <= tol_pos) & (rot_error <= tol_rot)
    outside_cost = 1.0 + pos_error / tol_pos + rot_error / tol_rot
    return np.where(inside, motion / (1.0 + motion), outside_cost)


@dataclass(frozen=True)
class SwarmSettings:
    """Improved swarm: a seed-centred cloud scored on the lexicographic cost; its best particles start LM.

    Velocity updates were measured slower than spending the same time in LM restarts (docs/kinematics.md),
    so the swarm is a scored initialisation: no iterations.
    """

    particles: int = 24
    starts: int = 3  # best particles handed to LM per restart


def improved_swarm(
    chain: ChainArrays,
    base_T_target: pin.SE3,
    seed: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    weights_sq: np.ndarray,
    tol_pos: float,
    tol_rot: float,
    spread: float,
    rng: np.random.Generator,
    settings: SwarmSettings = SwarmSettings(),
) -> np.ndarray:
    """The `settings.starts` best particles of a cloud N(seed, (spread·range)²) clipped to the limits (uniform if spread ≥ 1).

    Scored by the compiled lexicographic cost (`lm.score`), so that early restarts stay near the seed
    and favour small joint motion.
    """
    n, dof = settings.particles, len(seed)
    if spread >= 1.0:
        X = rng.uniform(lower, upper, size=(n, dof))
    else:
        X = np.clip(seed + rng.normal(0.0, spread, size=(n, dof)) * (upper - lower), lower, upper)
    f = score(chain, np.ascontiguousarray(base_T_target.rotation), np.ascontiguousarray(base_T_target.translation),
              X, seed, weights_sq, tol_pos, tol_rot)
    return X[np.argsort(f)[: settings.starts]]
