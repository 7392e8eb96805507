"""Collision checks with coal: robot vs world boxes/meshes and self-collision, per configuration and along trajectories.

Costs are kept low without giving up exactness:

* Per robot, once (`robot_geometry`, cached on the `TiagoModel`): the self-collision pair list (same and
  adjacent bodies and pairs touching at the neutral pose removed), a Pinocchio geometry model/data holding
  those pairs, each geometry's bounding sphere (and box, for the bodies fixed to the base), and the
  sweep radii that bound how far a point of a geometry moves per unit of joint motion.
* Per scene: only the obstacles some robot geometry can reach at all (its reach ball from the arm's root
  joint, or its fixed position) become coal objects, paired only with those geometries.
* Per check: a pair goes to coal only if its bounding volumes could touch. Along a joint segment
  q_a → q_b the relative displacement of two geometries is bounded by the sweep radii of the joints
  between them (Σ reach_j·|Δq_j|; joints above both move them rigidly together), so a pair whose
  bounding-volume distances d_a, d_b at the two ends satisfy d_a, d_b > 0 and d_a + d_b > bound cannot
  touch anywhere on the segment. Only the remaining pairs are checked, at subdivisions fine enough that
  none of their geometries moves more than max_sweep_m between two checks. The verdicts (and contacts)
  are those of checking every pair at every subdivision.
"""

from __future__ import annotations

import threading
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from kinematics.chain import joint_path
from kinematics.errors import InvalidArgumentError
from kinematics.robot import ATTACHED_PREFIX, TiagoModel, as_se3
from kinematics.trajectory import Trajectory

# The Hey5's safety box is a 0.2 × 0.115 × 0.18 m envelope around the whole hand: it always contains a
# grasped object, so it is left out by default; the palm and finger geometries are still checked.
DEFAULT_IGNORED_GEOMETRIES: tuple[str, ...] = ("hand_safety_box_0",)
# Between two checked configurations no point of a geometry that could touch something moves more than
# this: an obstacle 1 cm thick cannot be jumped over.
DEFAULT_MAX_SWEEP_M = 0.005
_EPS = 1e-9


@dataclass(frozen=True)
class WorldObstacle:
    """A world object: a box of full size size_xyz (m) centred at world_T_object, or a mesh file at that pose."""

    name: str
    world_T_object: pin.SE3 | np.ndarray
    size_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mesh_path: str | None = None
    mesh_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def shape(self) -> coal.CollisionGeometry:
        """The coal geometry (box or BVH mesh) in the object's own frame."""
        if self.mesh_path is not None:
            if not Path(self.mesh_path).exists():
                raise InvalidArgumentError(f"mesh {self.mesh_path!r} of obstacle {self.name!r} not found")
            return coal.MeshLoader().load(self.mesh_path, np.asarray(self.mesh_scale, dtype=float))
        size = np.asarray(self.size_xyz, dtype=float)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InvalidArgumentError(f"obstacle {self.name!r}: size_xyz must be 3 positive numbers")
        return coal.Box(*size)


@dataclass(frozen=True)
class Contact:
    """One colliding pair: a robot link and a world object or another robot link."""

    link: str
    other: str
    self_collision: bool


@dataclass(frozen=True)
class CollisionReport:
    """Contacts of one configuration (or the first colliding one of a trajectory)."""

    contacts: tuple[Contact, ...] = ()
    sample: int | None = None  # trajectory sample at (or just after) the first collision
    checked_configurations: int = 1
    max_sweep_m: float = 0.0  # largest displacement between two checks of a geometry that could touch something
    pair_checks: int = 0  # exact (coal) pair tests made; the rest were excluded by their bounding volumes

    @property
    def in_collision(self) -> bool:
        """True if any pair touches."""
        return bool(self.contacts)

    @property
    def self_collision(self) -> bool:
        """True if every contact is between two robot links."""
        return bool(self.contacts) and all(c.self_collision for c in self.contacts)

    def describe(self) -> str:
        """One line, e.g. 'arm_4_link with table1, arm_5_link with table1'."""
        return ", ".join(f"{c.link} with {c.other}" for c in self.contacts) or "no contact"

    def summary(self, links: int = 3) -> str:
        """Per other body, a few links: 'arm_5_link, arm_6_link, wrist_ft_link (+7 more links) with board'."""
        by_other: dict[str, list[str]] = {}
        for c in self.contacts:
            by_other.setdefault(c.other, []).append(c.link)
        parts = []
        for other, names in by_other.items():
            more = f" (+{len(names) - links} more links)" if len(names) > links else ""
            parts.append(f"{', '.join(names[:links])}{more} with {other}")
        return "; ".join(parts) or "no contact"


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


def _box_distance(points: np.ndarray, centre: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance from points (..., 3) to an oriented box (0 inside)."""
    local = (points - centre) @ rotation
    return np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=-1)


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


@dataclass
class CollisionScene:
    """Robot (reduced model) at a base pose among world obstacles, with the filtered collision pairs.

    Building a scene is cheap (the robot's self-collision data is shared); obstacles no robot geometry
    can reach from this base pose are dropped (`obstacles_in_reach`).
    """

    robot: TiagoModel
    world_T_base: pin.SE3
    obstacles: tuple[WorldObstacle, ...]
    ignored_geometries: tuple[str, ...] = DEFAULT_IGNORED_GEOMETRIES
    self_collision: bool = True
    obstacles_in_reach: tuple[WorldObstacle, ...] = field(init=False)

    def __post_init__(self) -> None:
        geo = self.geo = robot_geometry(self.robot)
        self.obstacles = tuple(self.obstacles)
        skip = set(self.ignored_geometries)
        checked = np.array([n not in skip for n in geo.names], dtype=bool)
        self._self_index = np.flatnonzero(checked[geo.self_pairs[:, 0]] & checked[geo.self_pairs[:, 1]]) \
            if self.self_collision else np.zeros(0, dtype=int)
        base_T_world = as_se3(self.world_T_base).inverse()
        gm = pin.GeometryModel()
        for g in self.robot.collision_model.geometryObjects:
            gm.addGeometryObject(g.copy())
        kept, centres, rotations, halves, first, second = [], [], [], [], [], []
        robot_ids = np.flatnonzero(checked)
        for obs in self.obstacles:
            shape = obs.shape()
            shape.computeLocalAABB()
            lo, hi = np.asarray(shape.aabb_local.min_, dtype=float), np.asarray(shape.aabb_local.max_, dtype=float)
            placement = base_T_world * as_se3(obs.world_T_object)
            c, Rm, h = placement.act(0.5 * (lo + hi)), np.asarray(placement.rotation).copy(), 0.5 * (hi - lo)
            near = robot_ids[_box_distance(geo.reach_centre[robot_ids], c, Rm, h) <= geo.reach_radius[robot_ids] + _EPS]
            if near.size == 0:
                continue  # out of reach of every robot geometry from this base pose
            k = len(kept)
            gid = gm.addGeometryObject(pin.GeometryObject(f"obstacle:{obs.name}", 0, 0, placement, shape))
            kept.append(obs)
            centres.append(c), rotations.append(Rm), halves.append(h)
            for g in near:
                first.append(int(g)), second.append(k)
                gm.addCollisionPair(pin.CollisionPair(int(g), gid))
        self.obstacles_in_reach = tuple(kept)
        self._world_geom = np.array(first, dtype=int)
        self._world_obs = np.array(second, dtype=int)
        self._obs_centre = np.array(centres).reshape(-1, 3)
        self._obs_rotation = np.array(rotations).reshape(-1, 3, 3)
        self._obs_half = np.array(halves).reshape(-1, 3)
        self._obs_local_centre = np.einsum("oi,oij->oj", self._obs_centre, self._obs_rotation)
        self._world_sweep = geo.sweep[self._world_geom]
        self._self_sweep = geo.pair_sweep[self._self_index]
        self.geometry_model = gm
        self._geometry_data = uncached_geometry_data(gm)
        self._data = self.robot.model.createData()

    # --- bounds ----------------------------------------------------------------------------------
    def _world_lower_bounds(self, C: np.ndarray) -> np.ndarray:
        """(N, Pw) lower bounds on robot geometry ↔ obstacle distances from sphere centres C (N, G, 3)."""
        if self._world_geom.size == 0:
            return np.zeros((len(C), 0))
        local = np.tensordot(C, self._obs_rotation, axes=([2], [1])) - self._obs_local_centre  # (N, G, O, 3)
        box = np.linalg.norm(np.maximum(np.abs(local) - self._obs_half, 0.0), axis=-1)  # (N, G, O)
        g = self._world_geom
        return box[:, g, self._world_obs] - self.geo.radius[g]

    def _bounds(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        C = self.geo.sphere_centres(Q)
        return self._world_lower_bounds(C), self.geo.self_lower_bounds(C, self._self_index)

    def sweep_bound(self, q_a: np.ndarray, q_b: np.ndarray) -> float:
        """Upper bound (m) on the displacement of any robot point along the joint segment q_a → q_b."""
        return float(np.max(self.geo.sweep @ np.abs(np.asarray(q_b) - np.asarray(q_a))))

    # --- exact tests on a subset of pairs ----------------------------------------------------------
    def _activate(self, world: np.ndarray, selfp: np.ndarray) -> None:
        gd = self._geometry_data
        gd.deactivateAllCollisionPairs()
        for k in world:
            gd.activateCollisionPair(int(k))
        sd = self.geo.self_data
        sd.deactivateAllCollisionPairs()
        for k in self._self_index[selfp]:
            sd.activateCollisionPair(int(k))

    def _collide(self, q: np.ndarray, world: np.ndarray, selfp: np.ndarray, stop_at_first: bool) -> bool:
        """Exact test of the activated pairs at q (world first)."""
        hit = False
        if world.size:
            hit = pin.computeCollisions(self.robot.model, self._data, self.geometry_model, self._geometry_data, q,
                                        stop_at_first)
            if hit and stop_at_first:
                return True
        if selfp.size:
            geo = self.geo
            hit = pin.computeCollisions(self.robot.model, geo.data, geo.self_model, geo.self_data, q,
                                        stop_at_first) or hit
        return hit

    def _contacts(self, world: np.ndarray, selfp: np.ndarray) -> tuple[Contact, ...]:
        geo = self.geo
        out = []
        gd = self._geometry_data
        for k in world:
            if gd.collisionResults[int(k)].isCollision():
                out.append(Contact(geo.links[self._world_geom[k]], self.obstacles_in_reach[self._world_obs[k]].name,
                                   False))
        sd = geo.self_data
        for p in selfp:
            k = int(self._self_index[p])
            if sd.collisionResults[k].isCollision():
                a, b = geo.self_pairs[k]
                out.append(Contact(geo.links[a], geo.links[b], True))
        return tuple(dict.fromkeys(out))

    def _check(self, q: np.ndarray, dw: np.ndarray, ds: np.ndarray, stop_at_first: bool) -> tuple[CollisionReport, int]:
        world, selfp = np.flatnonzero(dw <= _EPS), np.flatnonzero(ds <= _EPS)
        with self.geo.lock:
            self._activate(world, selfp)
            if not self._collide(q, world, selfp, stop_at_first):
                return CollisionReport(pair_checks=world.size + selfp.size), world.size + selfp.size
            return (CollisionReport(self._contacts(world, selfp), pair_checks=world.size + selfp.size),
                    world.size + selfp.size)

    # --- public checks -----------------------------------------------------------------------------
    def check(self, q: np.ndarray, *, stop_at_first: bool = False) -> CollisionReport:
        """Contacts of chain configuration q (robot vs obstacles and, if enabled, vs itself)."""
        q = self.robot.check_configuration(q, within_limits=False)
        dw, ds = self._bounds(q)
        return self._check(q, dw[0], ds[0], stop_at_first)[0]

    def check_path(self, configurations: np.ndarray, *, max_sweep_m: float = DEFAULT_MAX_SWEEP_M) -> CollisionReport:
        """First collision along consecutive configurations, interpolated linearly.

        Each pair that could touch on a segment is tested at subdivisions fine enough that neither of its
        members moves more than max_sweep_m relative to the other between two tests (a robot geometry
        against a fixed obstacle: its own displacement bound; two links: the bound from the joints
        between them); pairs whose bounding volumes stay apart over the whole segment are not tested. `sample` is the index of the first configuration at/after the first contact.
        """
        if not max_sweep_m > 0:
            raise InvalidArgumentError("max_sweep_m must be positive")
        Q = np.atleast_2d(np.asarray(configurations, dtype=float))
        Q = np.array([self.robot.check_configuration(q, within_limits=False) for q in Q])
        DW, DS = self._bounds(Q)
        first, tests = self._check(Q[0], DW[0], DS[0], False)
        if first.in_collision:
            return CollisionReport(first.contacts, 0, 1, 0.0, tests)
        if len(Q) == 1:
            return CollisionReport((), None, 1, 0.0, tests)
        geo = self.geo
        dQ = np.abs(np.diff(Q, axis=0))
        SW, SS = dQ @ self._world_sweep.T, dQ @ self._self_sweep.T

        def may_touch(D: np.ndarray, S: np.ndarray) -> np.ndarray:
            return ~((D[:-1] > _EPS) & (D[1:] > _EPS) & (D[:-1] + D[1:] > S + _EPS))

        active_w, active_s = may_touch(DW, SW), may_touch(DS, SS)
        checked, worst = 1, 0.0
        for k in range(1, len(Q)):
            world, selfp = np.flatnonzero(active_w[k - 1]), np.flatnonzero(active_s[k - 1])
            if world.size == 0 and selfp.size == 0:
                continue  # nothing can touch anywhere on this segment
            # each pair gets as many checks as its own motion needs: a robot geometry's displacement
            # against an obstacle, the relative displacement of the two links of a self pair
            sweep_w, sweep_s = SW[k - 1, world], SS[k - 1, selfp]
            steps_w = np.maximum(1, np.ceil(sweep_w / max_sweep_m - 1e-12)).astype(int)
            steps_s = np.maximum(1, np.ceil(sweep_s / max_sweep_m - 1e-12)).astype(int)
            worst = max(worst, float(np.max(sweep_w / steps_w, initial=0.0)), float(np.max(sweep_s / steps_s, initial=0.0)))
            with geo.lock:
                for m in np.unique(np.concatenate([steps_w, steps_s])):
                    w_m, s_m = world[steps_w == m], selfp[steps_s == m]
                    self._activate(w_m, s_m)
                    for s in range(1, m + 1):
                        q = Q[k - 1] + (Q[k] - Q[k - 1]) * (s / m)
                        checked += 1
                        tests += w_m.size + s_m.size
                        if self._collide(q, w_m, s_m, True):
                            full = self.check(q)  # every pair at this configuration, for the report
                            return CollisionReport(full.contacts, k, checked, worst, tests + full.pair_checks)
        return CollisionReport((), None, checked, worst, tests)

    def check_trajectory(self, trajectory: Trajectory, *, max_sweep_m: float = DEFAULT_MAX_SWEEP_M) -> CollisionReport:
        """check_path over a trajectory's samples; `sample` is the index of the first sample at/after the first contact."""
        return self.check_path(trajectory.positions, max_sweep_m=max_sweep_m)
