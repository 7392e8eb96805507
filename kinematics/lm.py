"""Levenberg–Marquardt pose refinement with the optimal-flexibility rule in the arm's null space, compiled with numba.

The whole refinement (forward kinematics, geometric Jacobian, rotation log, 6×6 Cholesky solve, the
null-space motion descent and the stopping rules) runs in one compiled loop over the chain's constant
parent placements (`SerialChain`): no Python call per iteration. Restart rounds (`restart_round`) score
a cloud of starts on the lexicographic cost and refine the best few in the same compiled code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from kinematics.chain import SerialChain

# Rotation errors are scaled so that the default tolerances (1 mm, 0.01 rad) weigh the same in the
# least-squares step; otherwise the metre-sized position error dominates and orientation lags.
ROTATION_SCALE_M_PER_RAD = 0.1
# Converge to a fraction of the tolerance so that the independent FK check never flips a success.
TOLERANCE_MARGIN = 0.5


@dataclass(frozen=True)
class LMSettings:
    """Step and stopping parameters of the refinement."""

    max_iterations: int = 60
    damping: float = 1e-4  # added to the error-proportional damping λ = damping + ‖e‖²
    null_gain: float = 0.5  # step along −P·∇flex, P the task null-space projector
    polish_iterations: int = 8  # null-space iterations after the first in-tolerance pose
    stall_iterations: int = 5  # give up when the error stops shrinking for this many steps


@dataclass
class LMOutcome:
    """Result of one refinement: best in-tolerance pose by flexibility, else the last pose."""

    q: np.ndarray
    inside: bool
    pos_error: float
    rot_error: float
    flex: float
    iterations: int


@dataclass(frozen=True)
class ChainArrays:
    """A SerialChain as the flat arrays the compiled kernels take."""

    parent_R: np.ndarray
    parent_p: np.ndarray
    axis: np.ndarray  # (n,) int: 0, 1, 2 for X, Y, Z
    prismatic: np.ndarray  # (n,) bool
    end_R: np.ndarray
    end_p: np.ndarray

    @classmethod
    def of(cls, chain: SerialChain) -> "ChainArrays":
        """The arrays of one chain (contiguous float64)."""
        c = np.ascontiguousarray
        return cls(c(chain.parent_R, dtype=float), c(chain.parent_p, dtype=float),
                   c(np.argmax(chain.axes, axis=1).astype(np.int64)), c(chain.prismatic, dtype=np.bool_),
                   c(chain.end_R, dtype=float), c(chain.end_p, dtype=float))

    def args(self) -> tuple:
        """Positional arguments of the kernels."""
        return self.parent_R, self.parent_p, self.axis, self.prismatic, self.end_R, self.end_p


_jit = numba.njit(cache=True, nogil=True, fastmath=False)


@_jit
def _fk_jacobian(q, parent_R, parent_p, axis, prismatic, end_R, end_p, R_out, p_out, J, want_j):
    """base_T_end (R_out, p_out) and, if want_j, the geometric Jacobian J (6, n) in the base frame."""
    n = q.shape[0]
    R = np.eye(3)
    p = np.zeros(3)
    A = np.empty((3, 3))
    zs = np.empty((n, 3))
    os_ = np.empty((n, 3))
    for k in range(n):
        for r in range(3):
            p[r] += R[r, 0] * parent_p[k, 0] + R[r, 1] * parent_p[k, 1] + R[r, 2] * parent_p[k, 2]
        for r in range(3):
            for c in range(3):
                A[r, c] = R[r, 0] * parent_R[k, 0, c] + R[r, 1] * parent_R[k, 1, c] + R[r, 2] * parent_R[k, 2, c]
        a = axis[k]
        for r in range(3):
            os_[k, r] = p[r]
        if prismatic[k]:
            for r in range(3):
                for c in range(3):
                    R[r, c] = A[r, c]
                p[r] += A[r, a] * q[k]
        else:
            i = (a + 1) % 3
            j = (a + 2) % 3
            cq, sq = math.cos(q[k]), math.sin(q[k])
            for r in range(3):
                R[r, a] = A[r, a]
                R[r, i] = cq * A[r, i] + sq * A[r, j]
                R[r, j] = cq * A[r, j] - sq * A[r, i]
        for r in range(3):
            zs[k, r] = R[r, a]
    for r in range(3):
        p_out[r] = p[r] + R[r, 0] * end_p[0] + R[r, 1] * end_p[1] + R[r, 2] * end_p[2]
        for c in range(3):
            R_out[r, c] = R[r, 0] * end_R[0, c] + R[r, 1] * end_R[1, c] + R[r, 2] * end_R[2, c]
    if want_j:
        for k in range(n):
            z0, z1, z2 = zs[k, 0], zs[k, 1], zs[k, 2]
            if prismatic[k]:
                J[0, k], J[1, k], J[2, k] = z0, z1, z2
                J[3, k], J[4, k], J[5, k] = 0.0, 0.0, 0.0
            else:
                d0, d1, d2 = p_out[0] - os_[k, 0], p_out[1] - os_[k, 1], p_out[2] - os_[k, 2]
                J[0, k] = z1 * d2 - z2 * d1
                J[1, k] = z2 * d0 - z0 * d2
                J[2, k] = z0 * d1 - z1 * d0
                J[3, k], J[4, k], J[5, k] = z0, z1, z2


@_jit
def _rotation_log(R_t, R, out):
    """ω with exp(ω)·R = R_t (log of R_t·Rᵀ), robust at small angles and near π; returns |ω|."""
    E = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            E[r, c] = R_t[r, 0] * R[c, 0] + R_t[r, 1] * R[c, 1] + R_t[r, 2] * R[c, 2]
    v0, v1, v2 = E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]
    cos = min(1.0, max(-1.0, 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)))
    sin = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    theta = math.atan2(sin, cos)
    if theta < math.pi - 1e-3:
        scale = 0.5 + theta * theta / 12.0 if sin < 1e-6 else theta / (2.0 * sin)
        out[0], out[1], out[2] = v0 * scale, v1 * scale, v2 * scale
        return theta
    # near π the skew part vanishes: the axis is the dominant column of (E + I)/2 = a·aᵀ
    k = 0
    for r in range(1, 3):
        if E[r, r] > E[k, k]:
            k = r
    col = np.empty(3)
    for r in range(3):
        col[r] = 0.5 * (E[r, k] + (1.0 if r == k else 0.0))
    norm = math.sqrt(max(col[k], 1e-300))
    sign = 1.0
    if col[0] * v0 + col[1] * v1 + col[2] * v2 < 0.0:
        sign = -1.0
    for r in range(3):
        out[r] = sign * theta * col[r] / norm
    return theta


@_jit
def _cholesky_solve(A, B, m):
    """Solve A·X = B in place of B for SPD A (6, 6) (destroyed); B (6, m)."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= A[i, k] * B[k, c]
            B[i, c] = s / A[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= A[k, i] * B[k, c]
            B[i, c] = s / A[i, i]


@_jit
def _refine(q0, seed, weights_sq, lower, upper, R_t, p_t, tol_pos, tol_rot, max_iterations, damping, null_gain,
            polish_iterations, stall_iterations, parent_R, parent_p, axis, prismatic, end_R, end_p, q_out):
    """One refinement from q0 (the kernel of `refine`); the best q goes to q_out. Returns (inside, pe, re, flex, it)."""
    n = q0.shape[0]
    s = ROTATION_SCALE_M_PER_RAD
    tp2 = (tol_pos * TOLERANCE_MARGIN) ** 2
    tr2 = (tol_rot * TOLERANCE_MARGIN) ** 2
    q = np.empty(n)
    for k in range(n):
        q[k] = min(max(q0[k], lower[k]), upper[k])
    R = np.empty((3, 3))
    p = np.empty(3)
    J = np.empty((6, n))
    e = np.empty(6)
    w = np.empty(3)
    A = np.empty((6, 6))
    B = np.empty((6, 1 + n))
    d = np.empty(n)
    g = np.empty(n)
    dq = np.empty(n)
    have_best = False
    best_flex, best_ep2, best_er2 = np.inf, np.inf, np.inf
    last_cost, stall, inside_count, first_inside = np.inf, 0, 0, 0
    ep2 = er2 = np.inf
    it = 0
    for it in range(1, max_iterations + 1):
        _fk_jacobian(q, parent_R, parent_p, axis, prismatic, end_R, end_p, R, p, J, True)
        for r in range(3):
            e[r] = p_t[r] - p[r]
        _rotation_log(R_t, R, w)
        e[3], e[4], e[5] = w[0], w[1], w[2]
        ep2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
        er2 = e[3] * e[3] + e[4] * e[4] + e[5] * e[5]
        flex = 0.0
        for k in range(n):
            d[k] = q[k] - seed[k]
            flex += weights_sq[k] * d[k] * d[k]
        if ep2 < tp2 and er2 < tr2:
            inside_count += 1
            if first_inside == 0:
                first_inside = it
            if flex < best_flex - 1e-6:
                have_best = True
                best_flex, best_ep2, best_er2 = flex, ep2, er2
                for k in range(n):
                    q_out[k] = q[k]
            elif inside_count > 2:
                break  # the null-space descent has stopped paying off
            if inside_count > polish_iterations or null_gain == 0.0:
                break
        elif have_best:
            if it - first_inside > 2 * polish_iterations:
                break
        else:
            cost = ep2 + s * s * er2
            if cost < 0.98 * last_cost:
                last_cost, stall = cost, 0
            else:
                stall += 1
                if stall >= stall_iterations:
                    break
        for r in range(3, 6):
            e[r] *= s
            for k in range(n):
                J[r, k] *= s
        cost = 0.0
        for r in range(6):
            cost += e[r] * e[r]
        for r in range(6):
            for c in range(r + 1):
                acc = 0.0
                for k in range(n):
                    acc += J[r, k] * J[c, k]
                A[r, c] = acc
                A[c, r] = acc
            A[r, r] += damping + cost
        for r in range(6):
            B[r, 0] = e[r]
        use_null = null_gain != 0.0 and have_best
        m = 1
        if use_null:
            m = 1 + n
            for r in range(6):
                for k in range(n):
                    B[r, 1 + k] = J[r, k]
        _cholesky_solve(A, B, m)
        for k in range(n):
            acc = 0.0
            for r in range(6):
                acc += J[r, k] * B[r, 0]
            dq[k] = acc
        if use_null:
            # −gain·(I − Jᵀ(JJᵀ+λ)⁻¹J)·W·d
            for k in range(n):
                g[k] = weights_sq[k] * d[k]
            for k in range(n):
                acc = g[k]
                for c in range(n):
                    pjc = 0.0
                    for r in range(6):
                        pjc += J[r, k] * B[r, 1 + c]
                    acc -= pjc * g[c]
                dq[k] -= null_gain * acc
        for k in range(n):
            q[k] = min(max(q[k] + dq[k], lower[k]), upper[k])
    if have_best:
        return True, math.sqrt(best_ep2), math.sqrt(best_er2), best_flex, it
    flex = 0.0
    for k in range(n):
        q_out[k] = q[k]
        flex += weights_sq[k] * (q[k] - seed[k]) ** 2
    return False, math.sqrt(ep2), math.sqrt(er2), flex, it


@_jit
def _refine_many(Q0, seeds, weights_sq, lower, upper, R_t, p_t, tol_pos, tol_rot, max_iterations, damping, null_gain,
                 polish_iterations, stall_iterations, parent_R, parent_p, axis, prismatic, end_R, end_p,
                 Q_out, inside, pe, re, flex, iters):
    """_refine for every row (its own start, seed and target)."""
    for i in range(Q0.shape[0]):
        ok, a, b, f, it = _refine(Q0[i], seeds[i], weights_sq, lower, upper, R_t[i], p_t[i], tol_pos, tol_rot,
                                  max_iterations, damping, null_gain, polish_iterations, stall_iterations,
                                  parent_R, parent_p, axis, prismatic, end_R, end_p, Q_out[i])
        inside[i], pe[i], re[i], flex[i], iters[i] = ok, a, b, f, it


@_jit
def _score(Q, seed, weights_sq, R_t, p_t, tol_pos, tol_rot, parent_R, parent_p, axis, prismatic, end_R, end_p, out):
    """Lexicographic cost of each row of Q: motion/(1+motion) inside tolerance, 1 + normalised error outside."""
    n = Q.shape[1]
    R = np.empty((3, 3))
    p = np.empty(3)
    J = np.empty((6, n))
    w = np.empty(3)
    for i in range(Q.shape[0]):
        _fk_jacobian(Q[i], parent_R, parent_p, axis, prismatic, end_R, end_p, R, p, J, False)
        pe = math.sqrt((p[0] - p_t[0]) ** 2 + (p[1] - p_t[1]) ** 2 + (p[2] - p_t[2]) ** 2)
        re = _rotation_log(R_t, R, w)
        if pe <= tol_pos and re <= tol_rot:
            m = 0.0
            for k in range(n):
                m += weights_sq[k] * (Q[i, k] - seed[k]) ** 2
            out[i] = m / (1.0 + m)
        else:
            out[i] = 1.0 + pe / tol_pos + re / tol_rot


def _settings_args(settings: LMSettings) -> tuple:
    return (settings.max_iterations, settings.damping, settings.null_gain, settings.polish_iterations,
            settings.stall_iterations)


def refine(chain: ChainArrays, R_t: np.ndarray, p_t: np.ndarray, q0: np.ndarray, seed: np.ndarray,
           weights_sq: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol_pos: float, tol_rot: float,
           settings: LMSettings = LMSettings()) -> LMOutcome:
    """Damped least squares towards the target; once inside tolerance, descend Σ w²(q−seed)² in the null space."""
    q_out = np.empty(len(q0))
    inside, pe, re, flex, it = _refine(np.asarray(q0, dtype=float), seed, weights_sq, lower, upper, R_t, p_t,
                                       tol_pos, tol_rot, *_settings_args(settings), *chain.args(), q_out)
    return LMOutcome(q_out, bool(inside), pe, re, flex, it)


@dataclass
class BatchLMOutcome:
    """Per-row result of the refinement of many starts."""

    Q: np.ndarray
    inside: np.ndarray
    pos_error: np.ndarray
    rot_error: np.ndarray
    flex: np.ndarray
    iterations: np.ndarray


def refine_batch(chain: ChainArrays, R_targets: np.ndarray, p_targets: np.ndarray, Q0: np.ndarray,
                 seeds: np.ndarray, weights_sq: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 tol_pos: float, tol_rot: float, settings: LMSettings = LMSettings()) -> BatchLMOutcome:
    """The same refinement for N rows (own start, seed and target each), in one compiled call."""
    n, dof = Q0.shape
    out = BatchLMOutcome(np.empty((n, dof)), np.zeros(n, dtype=np.bool_), np.empty(n), np.empty(n), np.empty(n),
                         np.zeros(n, dtype=np.int64))
    c = np.ascontiguousarray
    _refine_many(c(Q0, dtype=float), c(seeds, dtype=float), weights_sq, lower, upper, c(R_targets, dtype=float),
                 c(p_targets, dtype=float), tol_pos, tol_rot, *_settings_args(settings), *chain.args(),
                 out.Q, out.inside, out.pos_error, out.rot_error, out.flex, out.iterations)
    return out


def score(chain: ChainArrays, R_t: np.ndarray, p_t: np.ndarray, Q: np.ndarray, seed: np.ndarray,
          weights_sq: np.ndarray, tol_pos: float, tol_rot: float) -> np.ndarray:
    """The lexicographic cost (`pso.lexicographic_cost`) of each row of Q, compiled."""
    out = np.empty(len(Q))
    _score(np.ascontiguousarray(Q, dtype=float), seed, weights_sq, R_t, p_t, tol_pos, tol_rot, *chain.args(), out)
    return out
