"""The physical layer: planned paths, the end-effector path, grasp and approach poses, contacts, joint series."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin
import rerun as rr

from . import paths
from .transforms import rotation_to_quaternion

PATH_COLORS = {"approach": (80, 200, 255, 255), "grasp": (40, 230, 120, 255), "drive": (255, 255, 255, 255)}
EE_COLOR = (255, 80, 200, 255)
CONTACT_COLOR = (255, 30, 30, 255)


def log_planned_path(rec: rr.RecordingStream, name: str, positions: np.ndarray,
                     color: Sequence[int] | None = None) -> None:
    """A planned end-effector (or base) path as one line strip at `/physical/trajectory/<name>`."""
    positions = np.asarray(positions, dtype=np.float32)
    rec.log(f"{paths.TRAJECTORY}/{name}",
            rr.LineStrips3D([positions], colors=[color or PATH_COLORS.get(name, (255, 255, 0, 255))],
                            radii=0.004, labels=[f"{name} ({len(positions)} samples)"], show_labels=False))


def send_ee_path(rec: rr.RecordingStream, times: np.ndarray, positions: np.ndarray) -> None:
    """The end-effector position at each time (one row per frame) at `/physical/ee_path`, via send_columns.

    The blueprint shows this entity with a time range from the start to the cursor, so the path so far
    is drawn as a trail.
    """
    positions = np.asarray(positions, dtype=np.float32)
    n = len(positions)
    rec.send_columns(
        paths.EE_PATH,
        indexes=[paths.time_column(np.asarray(times, dtype=float))],
        columns=[*rr.Points3D.columns(positions=positions).partition(np.ones(n, dtype=np.int32)),
                 *rr.Points3D.columns(colors=np.tile(np.array(EE_COLOR, dtype=np.uint8), (n, 1)),
                                      radii=np.full(n, 0.008, dtype=np.float32))],
    )


def send_joint_series(rec: rr.RecordingStream, times: np.ndarray, joint_names: Sequence[str],
                      positions: np.ndarray) -> None:
    """Each joint's planned position as a scalar series at `/physical/joints/<joint>`."""
    positions = np.asarray(positions, dtype=float)
    index = [paths.time_column(np.asarray(times, dtype=float))]
    for k, name in enumerate(joint_names):
        rec.send_columns(f"{paths.PHYSICAL}/joints/{name}", indexes=index,
                         columns=rr.Scalars.columns(scalars=positions[:, k]))


def _log_axes(rec: rr.RecordingStream, entity: str, pose: pin.SE3, label: str, length: float) -> None:
    rec.log(entity, rr.Transform3D(translation=pose.translation,
                                   quaternion=rr.Quaternion(xyzw=rotation_to_quaternion(pose.rotation))),
            rr.TransformAxes3D(axis_length=length))
    rec.log(f"{entity}/label", rr.Points3D([[0.0, 0.0, 0.0]], radii=[0.006], labels=[label], show_labels=False,
                                           colors=[(255, 255, 255, 255)]))


def log_grasp_poses(rec: rr.RecordingStream, world_T_approach: pin.SE3 | None, world_T_grasp: pin.SE3 | None,
                    *, axis_length: float = 0.08) -> None:
    """Approach and grasp poses of the grasp frame as axes at `/physical/grasp/approach|grasp`."""
    if world_T_approach is not None:
        _log_axes(rec, paths.APPROACH_POSE, world_T_approach, "approach", axis_length)
    if world_T_grasp is not None:
        _log_axes(rec, paths.GRASP_POSE, world_T_grasp, "grasp", axis_length)


def log_contacts(rec: rr.RecordingStream, contacts: Sequence, link_positions: Mapping[str, np.ndarray],
                 other_positions: Mapping[str, np.ndarray] | None = None) -> None:
    """Collisions highlighted at `/physical/contacts`: a red marker on each link involved, labelled with the pair.

    `contacts` are `kinematics.collision_report.Contact`s (link, other, self_collision); positions are world
    positions of the links (and of the obstacles, for a line to them). An empty list clears the highlight.
    """
    if not contacts:
        rec.log(paths.CONTACTS, rr.Clear(recursive=True))
        return
    other_positions = other_positions or {}
    points, labels, lines = [], [], []
    for c in contacts:
        p = np.asarray(link_positions.get(c.link, (np.nan,) * 3), dtype=float)
        if not np.all(np.isfinite(p)):
            continue
        q = link_positions.get(c.other) if c.self_collision else other_positions.get(c.other)
        points.append(p)
        labels.append(f"collision: {c.link} with {c.other}")
        if q is not None:
            lines.append([p, np.asarray(q, dtype=float)])
    rec.log(paths.CONTACTS, rr.Points3D(points, radii=[0.04] * len(points), colors=[CONTACT_COLOR] * len(points),
                                        labels=labels, show_labels=True))
    if lines:
        rec.log(f"{paths.CONTACTS}/pairs", rr.LineStrips3D(lines, colors=[CONTACT_COLOR], radii=0.006))
    rec.log(f"{paths.CONTACTS}/log", rr.TextLog("; ".join(labels), level=rr.TextLogLevel.WARN))
