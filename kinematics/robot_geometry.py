"""A robot's collision data, derived once per model (`robot_geometry`): the self pairs and the bounds that cull them.

The self-collision pair list (same and adjacent bodies and pairs touching at the neutral pose removed),
a Pinocchio geometry model/data holding those pairs, each geometry's bounding sphere (and box, for the
bodies fixed to the base), its reach ball, and the sweep radii that bound how far a point of a geometry
moves per unit of joint motion (see `collision` for how a scene uses them).
"""

from __future__ import annotations

import threading
import warnings

import numpy as np
import pinocchio as pin

from kinematics.chain import joint_path
from kinematics.robot import ATTACHED_PREFIX, TiagoModel


def uncached_geometry_data(geometry_model: pin.GeometryModel) -> pin.GeometryData:
    """GeometryData whose collision requests do not warm-start GJK from the previous call's result.

    Pinocchio enables coal's cached GJK guess; reused across configurations, a stale guess made
    computeCollisions miss a convex hand link 1.5 mm deep in a box (measured), so every check starts fresh.
    """
    data = pin.GeometryData(geometry_model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the flag is deprecated in favour of gjk_initial_guess, which does not clear it
        for request in data.collisionRequests:
            request.enable_cached_gjk_guess = False
    return data


class RobotGeometry:
    """Collision data of one robot model, derived once: use `robot_geometry(robot)`.

    Holds a Pinocchio geometry data for the self pairs and model scratch data: checks through one
    RobotGeometry are serialised by its lock.
    """

    def __init__(self, robot: TiagoModel) -> None:
        model, gm = robot.model, robot.collision_model
        self.robot = robot
        self.ngeoms = gm.ngeoms
        self.names: tuple[str, ...] = tuple(g.name for g in gm.geometryObjects)
        # a body attached to the robot (a held object) is named for itself, the links for their frames
        self.attached = np.array([g.name.startswith(ATTACHED_PREFIX) for g in gm.geometryObjects], dtype=bool)
        self.links: tuple[str, ...] = tuple(
            f"{g.name[len(ATTACHED_PREFIX):]} (held)" if att else model.frames[g.parentFrame].name
            for g, att in zip(gm.geometryObjects, self.attached))
        self.joint = np.array([g.parentJoint for g in gm.geometryObjects], dtype=int)
        centres, radii, obb_c, obb_R, obb_h = [], [], [], [], []
        for g in gm.geometryObjects:
            geo = g.geometry
            geo.computeLocalAABB()
            lo, hi = np.asarray(geo.aabb_local.min_, dtype=float), np.asarray(geo.aabb_local.max_, dtype=float)
            centres.append(g.placement.act(np.asarray(geo.aabb_center, dtype=float)))
            radii.append(float(geo.aabb_radius))
            obb_c.append(g.placement.act(0.5 * (lo + hi)))
            obb_R.append(np.asarray(g.placement.rotation).copy())
            obb_h.append(0.5 * (hi - lo))
        self.centre_local = np.array(centres)  # bounding-sphere centre in the parent joint's frame
        self.radius = np.array(radii)
        self.obb_centre, self.obb_rotation, self.obb_half = np.array(obb_c), np.array(obb_R), np.array(obb_h)
        self.moving = self.joint > 0
        self.sweep, self.ancestors = self._sweep_radii(model)
        self.reach_centre, self.reach_radius = self._reach_balls(robot)
        self.self_pairs = self._self_pairs(model, gm)
        pairs = self.self_pairs
        a_anc, b_anc = self.ancestors[self.joint[pairs[:, 0]]], self.ancestors[self.joint[pairs[:, 1]]]
        # relative motion of a pair: only the joints between the two bodies change their distance
        self.pair_sweep = (self.sweep[pairs[:, 1]] * (b_anc & ~a_anc) + self.sweep[pairs[:, 0]] * (a_anc & ~b_anc))
        self.pair_fixed_first = ~self.moving[pairs[:, 0]]  # the first is fixed to the base: use its box
        self.pair_fixed_second = ~self.moving[pairs[:, 1]] & self.moving[pairs[:, 0]]
        self.self_model = gm.copy()
        for a, b in pairs:
            self.self_model.addCollisionPair(pin.CollisionPair(int(a), int(b)))
        self.self_data = uncached_geometry_data(self.self_model)
        self.data = model.createData()
        self.lock = threading.RLock()
        # joints of robot.chain in order, to place every geometry with one vectorised FK over many q
        chain_joints = joint_path(model, model.frames[robot.tool_frame_id].parentJoint)
        on_chain = {jid: k + 1 for k, jid in enumerate(chain_joints)}  # slot 0: the base
        self._slot = np.array([on_chain.get(int(jid), -1) if jid > 0 else 0 for jid in self.joint], dtype=int)
        self._vectorised = bool(np.all(self._slot >= 0)) and len(chain_joints) == model.nq
        # fixed geometries' boxes, and where each self pair's members sit among fixed / all geometries
        self.fixed = np.flatnonzero(~self.moving)
        self._fixed_slot = np.full(self.ngeoms, -1, dtype=int)
        self._fixed_slot[self.fixed] = np.arange(self.fixed.size)
        RF = self.obb_rotation[self.fixed]
        self._fixed_R = RF
        self._fixed_c = np.einsum("fi,fij->fj", self.obb_centre[self.fixed], RF)  # box centre in its own frame
        self._fixed_h = self.obb_half[self.fixed]

    # --- derived once -------------------------------------------------------------------------
    def _sweep_radii(self, model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
        """R (geoms, nq): bound on how far a point of geometry g moves per unit of joint j; ancestor masks (njoints, nq)."""
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        R = np.zeros((self.ngeoms, model.nq))
        for gi in range(self.ngeoms):
            reach = float(np.linalg.norm(self.centre_local[gi])) + float(self.radius[gi])
            for j in reversed(joint_path(model, int(self.joint[gi]))):
                idx = model.joints[j].idx_q
                prismatic = model.joints[j].shortname()[-2] == "P"
                R[gi, idx] = 1.0 if prismatic else reach
                if prismatic:
                    reach += max(abs(lo[idx]), abs(hi[idx]))
                reach += float(np.linalg.norm(model.jointPlacements[j].translation))
        anc = np.zeros((model.njoints, model.nq), dtype=bool)
        for j in range(1, model.njoints):
            for k in joint_path(model, j):
                anc[j, model.joints[k].idx_q] = True
        return R, anc

    def _reach_balls(self, robot: TiagoModel) -> tuple[np.ndarray, np.ndarray]:
        """Per geometry, a ball (base frame) containing it at every in-limit configuration."""
        model = robot.model
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        centres, radii = np.zeros((self.ngeoms, 3)), np.zeros(self.ngeoms)
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        for gi in range(self.ngeoms):
            j = int(self.joint[gi])
            if j == 0:
                centres[gi], radii[gi] = self.centre_local[gi], self.radius[gi]
                continue
            reach = float(np.linalg.norm(self.centre_local[gi])) + float(self.radius[gi])
            path = joint_path(model, j)
            for k in reversed(path[1:]):
                idx = model.joints[k].idx_q
                if model.joints[k].shortname()[-2] == "P":
                    reach += max(abs(lo[idx]), abs(hi[idx]))
                reach += float(np.linalg.norm(model.jointPlacements[k].translation))
            j = path[0]
            origin = np.asarray(model.jointPlacements[j].translation, dtype=float).copy()
            short = model.joints[j].shortname()
            if short[-2] == "P":  # a prismatic root (the torso): its origin slides along the axis
                idx = model.joints[j].idx_q
                axis = np.asarray(model.jointPlacements[j].rotation)[:, "XYZ".index(short[-1])]
                origin += axis * 0.5 * (lo[idx] + hi[idx])
                reach += 0.5 * (hi[idx] - lo[idx])
            centres[gi], radii[gi] = origin, reach
        return centres, radii

    def _self_pairs(self, model: pin.Model, gm: pin.GeometryModel) -> np.ndarray:
        """Pairs that can change and are not in contact at the neutral pose, excluding same/adjacent bodies."""
        candidates, attached = [], []
        for a in range(self.ngeoms):
            for b in range(a + 1, self.ngeoms):
                ja, jb = int(self.joint[a]), int(self.joint[b])
                if ja == jb:
                    continue  # same rigid body (incl. both fixed to the base; a held object and its hand)
                if self.attached[a] or self.attached[b]:
                    attached.append((a, b))  # a held object meets every other link, touching at neutral or not
                elif not (model.parents[ja] == jb or model.parents[jb] == ja):  # adjacent links always touch
                    candidates.append((a, b))
        probe = gm.copy()
        for a, b in candidates:
            probe.addCollisionPair(pin.CollisionPair(a, b))
        probe_data = uncached_geometry_data(probe)
        pin.computeCollisions(model, model.createData(), probe, probe_data, pin.neutral(model), False)
        kept = [pair for pair, res in zip(candidates, probe_data.collisionResults) if not res.isCollision()]
        return np.array(kept + attached, dtype=int).reshape(-1, 2)

    # --- per configuration ----------------------------------------------------------------------
    def sphere_centres(self, Q: np.ndarray) -> np.ndarray:
        """Base-frame bounding-sphere centres (N, G, 3) of every geometry for each configuration row of Q."""
        model = self.robot.model
        Q = np.atleast_2d(Q)
        if self._vectorised:
            Rc, pc = self.robot.chain.joint_frames(Q)
            Rj = np.concatenate([np.broadcast_to(np.eye(3), (len(Q), 1, 3, 3)), Rc], axis=1)
            pj = np.concatenate([np.zeros((len(Q), 1, 3)), pc], axis=1)
            slot = self._slot
        else:
            nj = model.njoints
            Rj, pj = np.empty((len(Q), nj, 3, 3)), np.empty((len(Q), nj, 3))
            with self.lock:
                for s, q in enumerate(Q):
                    pin.forwardKinematics(model, self.data, q)
                    for j in range(nj):
                        Rj[s, j], pj[s, j] = self.data.oMi[j].rotation, self.data.oMi[j].translation
            slot = self.joint
        return np.einsum("sgij,gj->sgi", Rj[:, slot], self.centre_local) + pj[:, slot]

    def self_lower_bounds(self, C: np.ndarray, pair_index: np.ndarray) -> np.ndarray:
        """Lower bounds (N, P) on the distance of self pairs (rows of self_pairs) from sphere centres C (N, G, 3)."""
        pairs = self.self_pairs[pair_index]
        a, b = pairs[:, 0], pairs[:, 1]
        d = np.linalg.norm(C[:, a] - C[:, b], axis=-1) - self.radius[a] - self.radius[b]
        # a body fixed to the base: its box is much tighter than its sphere
        local = np.tensordot(C, self._fixed_R, axes=([2], [1])) - self._fixed_c  # (N, G, F, 3)
        box = np.linalg.norm(np.maximum(np.abs(local) - self._fixed_h, 0.0), axis=-1)  # (N, G, F)
        for mask, fixed, other in ((self.pair_fixed_first[pair_index], a, b),
                                   (self.pair_fixed_second[pair_index], b, a)):
            p = np.flatnonzero(mask)
            if p.size:
                d[:, p] = box[:, other[p], self._fixed_slot[fixed[p]]] - self.radius[other[p]]
        return d


def robot_geometry(robot: TiagoModel) -> RobotGeometry:
    """The robot's collision data, built on first use and kept on the TiagoModel."""
    return robot.cached("collision.geometry", RobotGeometry)
