"""Collision checks with coal: robot vs world boxes/meshes and self-collision, per configuration and along trajectories.

Costs are kept low without giving up exactness:

* Per robot, once (`robot_geometry.robot_geometry`, cached on the `TiagoModel`): the self-collision pair list (same and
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

from dataclasses import dataclass, field
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from kinematics.collision_report import CollisionReport, Contact
from kinematics.errors import InvalidArgumentError
from kinematics.robot import TiagoModel, as_se3
from kinematics.robot_geometry import robot_geometry, uncached_geometry_data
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

def _box_distance(points: np.ndarray, centre: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance from points (..., 3) to an oriented box (0 inside)."""
    local = (points - centre) @ rotation
    return np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=-1)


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
