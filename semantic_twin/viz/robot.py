"""TIAGo in Rerun: visual and collision geometry logged once (static), link poses from Pinocchio FK (temporal).

Every link with geometry gets an entity `/geometric/robot/<link>` (and `/physical/collision/<link>`)
whose *temporal* Transform3D is its world pose; the meshes sit below it as
`<link>/<geometry>` with a *static* Transform3D (the geometry's placement in the link frame) — never a
static transform on the link entity itself, which would hide the temporal ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import coal
import numpy as np
import pinocchio as pin
import rerun as rr

from . import paths
from .transforms import rotation_to_quaternion


@dataclass(frozen=True)
class _Geometry:
    link: str
    name: str
    local: pin.SE3  # placement in the link frame
    archetype: Any  # an rr archetype: Asset3D, Mesh3D, Boxes3D, Capsules3D, ...


def _mesh3d(geometry, rgba) -> rr.Mesh3D:
    if isinstance(geometry, coal.Convex):  # the collision model's solid hull of a link mesh
        vertices = np.asarray(geometry.points(), dtype=np.float32)
        triangles = (geometry.polygons(i) for i in range(geometry.num_polygons))
    else:
        vertices = np.asarray(geometry.vertices(), dtype=np.float32)
        triangles = (geometry.tri_indices(i) for i in range(geometry.num_tris))
    tris = np.array([[t[0], t[1], t[2]] for t in triangles], dtype=np.uint32)
    return rr.Mesh3D(vertex_positions=vertices, triangle_indices=tris, albedo_factor=rgba)


def _primitive(geometry, rgba) -> object | None:
    kind = type(geometry).__name__
    if kind == "Box":
        return rr.Boxes3D(half_sizes=[np.asarray(geometry.halfSide)], colors=[rgba], fill_mode="solid")
    if kind == "Cylinder":
        return rr.Cylinders3D(lengths=[2.0 * geometry.halfLength], radii=[geometry.radius], colors=[rgba],
                              fill_mode="solid")
    if kind == "Sphere":
        return rr.Ellipsoids3D(half_sizes=[[geometry.radius] * 3], colors=[rgba], fill_mode="solid")
    return None


def _rgba(color: np.ndarray, alpha: float | None = None) -> list[int]:
    c = [int(round(255 * float(v))) for v in np.clip(color, 0.0, 1.0)]
    if alpha is not None:
        c[3] = int(round(255 * alpha))
    return c


class RobotView:
    """Logs TIAGo (full Pinocchio model of a `kinematics.robot.TiagoModel`) at a base pose and configuration."""

    def __init__(self, robot, *, collision_alpha: float = 0.45) -> None:
        self.robot = robot
        self.model: pin.Model = robot.full_model
        self.data = self.model.createData()
        self._asset_cache: dict[str, bytes] = {}
        self.visual = self._geometries(robot.full_visual_model, collision=False, alpha=collision_alpha)
        self.collision = self._geometries(robot.full_collision_model, collision=True, alpha=collision_alpha)
        links = dict.fromkeys(g.link for g in self.visual + self.collision)
        self.links: tuple[str, ...] = tuple(links)
        self.visual_links: tuple[str, ...] = tuple(dict.fromkeys(g.link for g in self.visual))
        self.collision_links: tuple[str, ...] = tuple(dict.fromkeys(g.link for g in self.collision))
        self._frame_ids = [int(self.model.getFrameId(name)) for name in self.links]

    # --- geometry ------------------------------------------------------------------------------
    def _geometries(self, gm: pin.GeometryModel, *, collision: bool, alpha: float) -> list[_Geometry]:
        model = self.model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        pin.updateFramePlacements(model, data)
        out = []
        for g in gm.geometryObjects:
            link = model.frames[g.parentFrame].name
            local = data.oMf[g.parentFrame].inverse() * data.oMi[g.parentJoint] * g.placement
            color = np.array(g.meshColor) if not collision else np.array([0.95, 0.35, 0.1, 1.0])
            rgba = _rgba(color, alpha if collision else None)
            archetype = _primitive(g.geometry, rgba)
            if archetype is None:
                path = Path(g.meshPath)
                if not collision and path.suffix.lower() in (".stl", ".obj", ".glb", ".gltf"):
                    blob = self._asset_cache.setdefault(str(path), path.read_bytes())
                    archetype = rr.Asset3D(contents=blob, media_type=_media_type(path), albedo_factor=rgba)
                else:  # collision meshes (some are .dae, which Rerun cannot read) from coal's BVH
                    archetype = _mesh3d(g.geometry, rgba)
            out.append(_Geometry(link, g.name, local, archetype))
        return out

    def log_geometry(self, rec: rr.RecordingStream, *, collision: bool = True) -> None:
        """Log every mesh and primitive once, static, under its link entity."""
        layers = [(paths.ROBOT, self.visual)] + ([(paths.COLLISION, self.collision)] if collision else [])
        for root, geometries in layers:
            for g in geometries:
                entity = f"{root}/{g.link}/{g.name}"
                quat = rotation_to_quaternion(g.local.rotation)
                rec.log(entity, rr.Transform3D(translation=g.local.translation, quaternion=rr.Quaternion(xyzw=quat)),
                        static=True)
                rec.log(entity, g.archetype, static=True)

    # --- poses ---------------------------------------------------------------------------------
    def full_configuration(self, q_chain: np.ndarray | None) -> np.ndarray:
        """Full-model configuration for a chain configuration (None: the locked/neutral configuration)."""
        if q_chain is None:
            return self.robot.locked_configuration.copy()
        return self.robot.full_configuration(q_chain)

    def link_poses(self, q_full: np.ndarray, world_T_base: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
        """World translations (L, 3) and rotations (L, 3, 3) of `self.links` at one configuration."""
        pin.forwardKinematics(self.model, self.data, q_full)
        pin.updateFramePlacements(self.model, self.data)
        oMf = self.data.oMf
        H = np.array([oMf[fid].homogeneous for fid in self._frame_ids])  # (L, 4, 4)
        W = world_T_base.homogeneous @ H
        return W[:, :3, 3], W[:, :3, :3]

    def log_pose(self, rec: rr.RecordingStream, q_full: np.ndarray, world_T_base: pin.SE3) -> None:
        """Log every link's pose at the recording's current time."""
        t, R = self.link_poses(q_full, world_T_base)
        quats = rotation_to_quaternion(R)
        for k, link in enumerate(self.links):
            tf = rr.Transform3D(translation=t[k], quaternion=rr.Quaternion(xyzw=quats[k]))
            for root in self._roots_of(link):
                rec.log(f"{root}/{link}", tf)

    def send_motion(self, rec: rr.RecordingStream, times: np.ndarray, q_full: np.ndarray,
                    world_T_base: pin.SE3 | Iterable[pin.SE3]) -> int:
        """Link poses for a whole motion (N full configurations at N times) through send_columns.

        `world_T_base` is one pose or one per frame. Links whose pose does not change get a single row.
        Returns the number of transforms sent.
        """
        times = np.asarray(times, dtype=float)
        q_full = np.atleast_2d(np.asarray(q_full, dtype=float))
        n = len(times)
        bases = [world_T_base] * n if isinstance(world_T_base, pin.SE3) else list(world_T_base)
        T = np.empty((n, len(self.links), 3))
        R = np.empty((n, len(self.links), 3, 3))
        for i in range(n):
            T[i], R[i] = self.link_poses(q_full[i], bases[i])
        sent = 0
        for k, link in enumerate(self.links):
            moving = n > 1 and (np.ptp(T[:, k], axis=0).max() > 1e-9 or np.ptp(R[:, k], axis=0).max() > 1e-9)
            rows = slice(None) if moving else slice(0, 1)
            columns = rr.Transform3D.columns(translation=T[rows, k], quaternion=rotation_to_quaternion(R[rows, k]))
            for root in self._roots_of(link):
                rec.send_columns(f"{root}/{link}", indexes=[paths.time_column(times[rows])], columns=columns)
                sent += len(times[rows])
        return sent

    def _roots_of(self, link: str) -> tuple[str, ...]:
        roots: tuple[str, ...] = ()
        if link in self.visual_links:
            roots += (paths.ROBOT,)
        if link in self.collision_links:
            roots += (paths.COLLISION,)
        return roots

    def frame_positions(self, q_full: np.ndarray, world_T_base: pin.SE3, frame: str) -> np.ndarray:
        """World positions (N, 3) of one frame along N full configurations."""
        fid = self.model.getFrameId(frame)
        q_full = np.atleast_2d(q_full)
        out = np.empty((len(q_full), 3))
        for i, q in enumerate(q_full):
            pin.forwardKinematics(self.model, self.data, q)
            out[i] = world_T_base.act(pin.updateFramePlacement(self.model, self.data, fid).translation)
        return out


def _media_type(path: Path) -> str:
    return {".stl": "model/stl", ".obj": "model/obj", ".glb": "model/gltf-binary",
            ".gltf": "model/gltf+json"}[path.suffix.lower()]
