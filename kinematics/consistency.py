"""Geometric consistency report: the paper's robot measurements recomputed from the URDF, with errors."""

from __future__ import annotations

import xml.etree.ElementTree as ET  # the URDF is a trusted, packaged file
from collections import Counter
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pinocchio as pin

from kinematics.robot import ARM_JOINTS, TORSO_JOINT, TiagoModel

PAPER_COMPONENTS = 89
PAPER_HEIGHT_M = 1.10
PAPER_CHASSIS_HEIGHT_M = 0.30
PAPER_CHASSIS_DIAMETER_M = 0.54
PAPER_TRAY_M = (0.60, 0.28, 0.33)
CHASSIS_GEOMETRY = "base_link_0"  # base.stl, the PMB2 chassis shell
# The paper's Table I, as (a, α, d, θ offset) per arm joint, standard D-H. The table prints α, a, d and
# the θ limits; a and d are evidently metres although its header says mm; it gives no θ offsets (0).
PAPER_DH: tuple[tuple[float, float, float, float], ...] = (
    (0.15505, 0.0, -0.151, 0.0),
    (0.125, np.pi / 2, -0.0165, 0.0),
    (0.0, -np.pi / 2, -0.0895, 0.0),
    (0.02, np.pi / 2, -0.027, 0.0),
    (0.02, -np.pi / 2, 0.162, 0.0),
    (0.0, np.pi / 2, 0.0, 0.0),
    (0.0, -np.pi / 2, 0.0, 0.0),
)


@dataclass(frozen=True)
class ConsistencyRow:
    """One line: quantity, value from the model, the paper's value, error (model − paper) and a note."""

    quantity: str
    model: str
    paper: str
    error: str
    note: str = ""


def _world_points(geometry_model: pin.GeometryModel, data: pin.GeometryData, index: int) -> np.ndarray:
    """World-frame vertices of a mesh, or the 8 corners of a primitive's local AABB."""
    g = geometry_model.geometryObjects[index]
    M = data.oMg[index]
    geo = g.geometry
    try:
        pts = np.asarray(geo.vertices())
    except AttributeError:
        geo.computeLocalAABB()
        lo, hi = np.asarray(geo.aabb_local.min_), np.asarray(geo.aabb_local.max_)
        pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return pts @ M.rotation.T + M.translation


def visual_extents(robot: TiagoModel, q_full: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per visual geometry: (min xyz, max xyz) in the base frame at full configuration q_full."""
    model, vm = robot.full_model, robot.full_visual_model
    data, vdata = model.createData(), pin.GeometryData(vm)
    pin.updateGeometryPlacements(model, data, vm, vdata, q_full)
    out = {}
    for i, g in enumerate(vm.geometryObjects):
        pts = _world_points(vm, vdata, i)
        out[g.name] = (pts.min(axis=0), pts.max(axis=0))
    return out


def urdf_counts(robot: TiagoModel) -> dict[str, int]:
    """Counts of URDF elements: links, joints by type, visual and collision geometries."""
    root = ET.parse(robot.urdf_path).getroot()
    joints = Counter(j.get("type") for j in root.findall("joint"))
    links = root.findall("link")
    counts = {
        "links": len(links),
        "joints": sum(joints.values()),
        "visuals": sum(len(link.findall("visual")) for link in links),
        "collisions": sum(len(link.findall("collision")) for link in links),
    }
    counts.update({f"joints_{k}": v for k, v in joints.items()})
    return counts


def _fmt_err(model: float, paper: float) -> str:
    return f"{(model - paper) * 100:+.1f} cm ({(model - paper) / paper:+.1%})"


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard D-H link transform Rot_z(θ)·Trans_z(d)·Trans_x(a)·Rot_x(α)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


def compare_dh(robot: TiagoModel, dh_rows: Sequence[tuple[float, float, float, float]], *, samples: int = 200,
               seed: int = 0) -> dict[str, float]:
    """Distance between a D-H table's tool point and the URDF's arm_tool_link over random arm configurations.

    dh_rows: (a, α, d, θ_offset) per arm joint, standard convention, expressed from arm_1's joint frame.
    Returns the median / max position error (m) of the tool point, both chains' maximum reach from the
    shoulder, and per D-H frame k = 1…7 the median distance (m) of its origin from the URDF frame it
    stands for (frame k sits on joint k+1's axis: arm_{k+1}_joint, and arm_tool_link for k = 7):
    "frame_k_median_m".
    """
    arm = TiagoModel(variant="tiago") if robot.with_torso else robot
    rng = np.random.default_rng(seed)
    base_T_shoulder = arm.full_model.jointPlacements[arm.full_model.getJointId(ARM_JOINTS[0])]
    torso = arm.fk(arm.mid_configuration(), "torso_lift_link")
    world_T_j1 = torso * base_T_shoulder
    targets = [f"arm_{k}_joint" for k in range(2, len(ARM_JOINTS) + 1)] + [arm.tool_frame]
    errors, reach_dh, reach_urdf = [], [], []
    frames: list[list[float]] = [[] for _ in dh_rows]
    for _ in range(samples):
        q = arm.random_configuration(rng)
        T = np.eye(4)
        for k, ((a, alpha, d, off), qi) in enumerate(zip(dh_rows, q)):
            T = T @ dh_transform(a, alpha, d, qi + off)
            if k < len(targets):
                frames[k].append(float(np.linalg.norm(T[:3, 3] - world_T_j1.actInv(arm.fk(q, targets[k])).translation)))
        urdf = world_T_j1.actInv(arm.fk(q)).translation
        errors.append(float(np.linalg.norm(T[:3, 3] - urdf)))
        reach_dh.append(float(np.linalg.norm(T[:3, 3])))
        reach_urdf.append(float(np.linalg.norm(urdf)))
    out = {"median_error_m": float(np.median(errors)), "max_error_m": float(np.max(errors)),
           "reach_dh_m": float(np.max(reach_dh)), "reach_urdf_m": float(np.max(reach_urdf))}
    out.update({f"frame_{k + 1}_median_m": float(np.median(f)) for k, f in enumerate(frames) if f})
    return out


def urdf_arm_offsets(robot: TiagoModel) -> list[tuple[str, float]]:
    """Length of each arm joint's origin offset from its parent joint (m), the lengths a D-H table must carry."""
    model = robot.full_model
    names = list(ARM_JOINTS)
    return [(n, float(np.linalg.norm(model.jointPlacements[model.getJointId(n)].translation))) for n in names] + [
        ("arm_tool_link", float(np.linalg.norm(robot.model.frames[robot.tool_frame_id].placement.translation)))
    ]


def consistency_report(robot: TiagoModel, paper_dh: Sequence[tuple[float, float, float, float]] | None = PAPER_DH
                       ) -> list[ConsistencyRow]:
    """Rows comparing the model with the paper's measured robot table and D-H table (PAPER_DH; None: skip it)."""
    counts = urdf_counts(robot)
    rows = [ConsistencyRow(
        "components", f"{counts['links']} links", str(PAPER_COMPONENTS), f"{counts['links'] - PAPER_COMPONENTS:+d}",
        f"we report URDF <link> elements (rigid bodies); joints {counts['joints']} "
        f"({', '.join(f'{v} {k[7:]}' for k, v in counts.items() if k.startswith('joints_'))}), "
        f"visual {counts['visuals']}, collision {counts['collisions']} geometries; no URDF count gives 89")]
    q = pin.neutral(robot.full_model)
    ext_down = visual_extents(robot, q)
    height_down = max(hi[2] for _, hi in ext_down.values())
    torso_idx = robot.full_model.joints[robot.full_model.getJointId(TORSO_JOINT)].idx_q
    q_up = q.copy()
    q_up[torso_idx] = robot.full_model.upperPositionLimit[torso_idx]
    height_up = max(hi[2] for _, hi in visual_extents(robot, q_up).values())
    rows.append(ConsistencyRow("overall height", f"{height_down * 100:.1f} cm (torso down)", "110 cm",
                               _fmt_err(height_down, PAPER_HEIGHT_M),
                               f"top of the visual meshes at neutral; torso up {height_up * 100:.1f} cm"))
    lo, hi = ext_down[CHASSIS_GEOMETRY]
    rows.append(ConsistencyRow("chassis height", f"{hi[2] * 100:.1f} cm", "30 cm", _fmt_err(hi[2], PAPER_CHASSIS_HEIGHT_M),
                               "top of base.stl above the ground"))
    footprint = hi[:2] - lo[:2]
    diameter = float(np.max(footprint))
    rows.append(ConsistencyRow("chassis diameter", f"{diameter * 100:.1f} cm", "54 cm",
                               _fmt_err(diameter, PAPER_CHASSIS_DIAMETER_M),
                               f"base.stl footprint {footprint[0] * 100:.1f} × {footprint[1] * 100:.1f} cm"))
    has_tray = any("tray" in g.name.lower() for g in robot.full_visual_model.geometryObjects)
    rows.append(ConsistencyRow("laptop tray", "present" if has_tray else "not in the model", "60 × 28 × 33 cm", "n/a",
                               "example-robot-data's TIAGo has no tray link or mesh"))
    offsets = urdf_arm_offsets(robot)
    long_links = ", ".join(f"{n} {d:.3f} m" for n, d in offsets if d > 0.1)
    reach = sum(d for _, d in offsets[1:])  # arm_1's own offset is its mount on the torso
    if paper_dh is None:
        rows.append(ConsistencyRow(
            "D-H table vs URDF", f"URDF arm reach ≤ {reach:.3f} m (sum of offsets arm_2 → tool)", "(not compared)",
            "n/a", f"long URDF offsets: {long_links}"))
    else:
        cmp = compare_dh(robot, paper_dh)
        rows.append(ConsistencyRow(
            "D-H table vs URDF", f"tool point error median {cmp['median_error_m']:.3f} m, max {cmp['max_error_m']:.3f} m",
            f"reach {cmp['reach_dh_m']:.3f} m", f"{cmp['reach_dh_m'] - cmp['reach_urdf_m']:+.3f} m reach",
            f"URDF reach {cmp['reach_urdf_m']:.3f} m; median distance of D-H frame k from its URDF frame: "
            + ", ".join(f"{k} {cmp[f'frame_{k}_median_m']:.3f} m" for k in range(1, len(paper_dh) + 1)
                        if f"frame_{k}_median_m" in cmp)
            + f"; long URDF offsets: {long_links}"))
    return rows


def render_markdown(rows: Sequence[ConsistencyRow]) -> str:
    """The rows as a markdown table."""
    lines = ["| quantity | model (URDF) | paper | error | note |", "|---|---|---|---|---|"]
    lines += [f"| {r.quantity} | {r.model} | {r.paper} | {r.error} | {r.note} |" for r in rows]
    return "\n".join(lines)
