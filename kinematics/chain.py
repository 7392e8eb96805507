"""Vectorised forward kinematics and Jacobians of the serial arm chain over many configurations."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kinematics.errors import InvalidArgumentError

_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def joint_path(model: pin.Model, joint: int) -> list[int]:
    """The joints from the model's root down to `joint` (inclusive, universe excluded), root first: the one tree walk."""
    path = []
    while joint > 0:
        path.append(int(joint))
        joint = model.parents[joint]
    path.reverse()
    return path


@dataclass(frozen=True)
class SerialChain:
    """The reduced model's joints as constant parent placements, axes and kinds, plus the end frame's offset."""

    parent_R: np.ndarray  # (n, 3, 3) parent_joint_R_joint at q = 0
    parent_p: np.ndarray  # (n, 3)
    axes: np.ndarray  # (n, 3) joint axis in the joint's own frame
    prismatic: np.ndarray  # (n,) bool
    end_R: np.ndarray  # (3, 3) last_joint_R_end_frame
    end_p: np.ndarray  # (3,)

    @classmethod
    def from_model(cls, model: pin.Model, end_frame_id: int) -> "SerialChain":
        """Extract the chain universe → end frame from a Pinocchio model whose joints form one serial chain."""
        frame = model.frames[end_frame_id]
        joints = joint_path(model, frame.parentJoint)
        for a, b in zip(joints, joints[1:]):
            if model.parents[b] != a:
                raise InvalidArgumentError("model is not a serial chain to the end frame")
        axes, prismatic = [], []
        for j in joints:
            short = model.joints[j].shortname()  # e.g. JointModelRZ, JointModelPZ
            kind, axis = short[-2], short[-1]
            if kind not in "RP" or axis not in _AXES or model.joints[j].nq != 1:
                raise InvalidArgumentError(f"unsupported joint type {short} in the chain")
            axes.append(_AXES[axis])
            prismatic.append(kind == "P")
        return cls(
            parent_R=np.array([model.jointPlacements[j].rotation for j in joints]),
            parent_p=np.array([model.jointPlacements[j].translation for j in joints]),
            axes=np.array(axes),
            prismatic=np.array(prismatic, dtype=bool),
            end_R=frame.placement.rotation.copy(),
            end_p=frame.placement.translation.copy(),
        )

    @property
    def n(self) -> int:
        """Number of joints in the chain."""
        return len(self.axes)

    def _walk(self, Q: np.ndarray) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """Per joint k, for each row of Q: its frame after its own motion (R, p) and its origin before it."""
        n_rows = Q.shape[0]
        R = np.broadcast_to(np.eye(3), (n_rows, 3, 3))
        p = np.zeros((n_rows, 3))
        for k in range(self.n):
            # origin of joint k, then its frame at q = 0, then the motion about/along its own axis
            p = p + R @ self.parent_p[k]
            A = R @ self.parent_R[k]
            a = int(np.argmax(self.axes[k]))
            origin = p
            if self.prismatic[k]:
                R = A
                p = p + A[:, :, a] * Q[:, k : k + 1]
            else:
                i, j = ((1, 2), (2, 0), (0, 1))[a]
                c, s = np.cos(Q[:, k])[:, None], np.sin(Q[:, k])[:, None]
                R = A.copy()
                R[:, :, i] = c * A[:, :, i] + s * A[:, :, j]
                R[:, :, j] = c * A[:, :, j] - s * A[:, :, i]
            yield k, R, p, origin

    def forward(self, Q: np.ndarray, *, with_joints: bool = False):
        """base_T_end for each row of Q (N, n) → (R (N,3,3), p (N,3)); with_joints adds each joint's world axis and origin."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        z_list, o_list = [], []
        R = np.broadcast_to(np.eye(3), (Q.shape[0], 3, 3))
        p = np.zeros((Q.shape[0], 3))
        for k, R, p, origin in self._walk(Q):
            o_list.append(origin)
            z_list.append(R[:, :, int(np.argmax(self.axes[k]))])
        p_end = p + R @ self.end_p
        R_end = R @ self.end_R
        if with_joints:
            return R_end, p_end, np.stack(z_list, axis=1), np.stack(o_list, axis=1)
        return R_end, p_end

    def joint_frames(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each joint's frame after its own motion, base_T_joint_k, for each row of Q: (R (N,n,3,3), p (N,n,3))."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        Rs, ps = np.empty((Q.shape[0], self.n, 3, 3)), np.empty((Q.shape[0], self.n, 3))
        for k, R, p, _ in self._walk(Q):
            Rs[:, k], ps[:, k] = R, p
        return Rs, ps

    def jacobian(self, Q: np.ndarray):
        """(R, p, J) with J (N, 6, n): rows 0-2 linear, 3-5 angular velocity of the end frame, in the base frame."""
        R, p, z, o = self.forward(Q, with_joints=True)
        lin = np.where(self.prismatic[None, :, None], z, np.cross(z, p[:, None, :] - o))
        ang = np.where(self.prismatic[None, :, None], 0.0, z)
        J = np.concatenate([lin.transpose(0, 2, 1), ang.transpose(0, 2, 1)], axis=1)
        return R, p, J


def rotation_error_vectors(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """ω (N, 3) in the base frame with exp(ω)·R = R_target (log of R_target·Rᵀ), robust near π."""
    E = np.einsum("...ij,...kj->...ik", R_target, R)
    E = np.atleast_3d(E) if E.ndim == 2 else E
    if E.ndim == 2:
        E = E[None]
    cos = np.clip((np.trace(E, axis1=1, axis2=2) - 1.0) * 0.5, -1.0, 1.0)
    theta = np.arccos(cos)
    vee = np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], axis=1)
    sin = np.sin(theta)
    scale = np.where(sin > 1e-6, theta / (2.0 * np.maximum(sin, 1e-12)), 0.5 + theta**2 / 12.0)
    omega = vee * scale[:, None]
    near_pi = theta > np.pi - 1e-3
    for i in np.flatnonzero(near_pi):  # the skew part vanishes at π: rare, let Pinocchio handle it
        omega[i] = pin.log3(E[i])
    return omega


def rotation_angles(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between each R and R_target, accurate for small angles."""
    E = np.einsum("...ij,...kj->...ik", R_target, R)
    if E.ndim == 2:
        E = E[None]
    cos = (np.trace(E, axis1=1, axis2=2) - 1.0) * 0.5
    vee = np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], axis=1)
    sin = 0.5 * np.linalg.norm(vee, axis=1)
    return np.arctan2(sin, cos)
