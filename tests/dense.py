"""Dense truth for planned motions: every configuration checked, samples ≤ 5 mm of tool or held-object travel apart."""

from __future__ import annotations

import numpy as np

from kinematics.robot import ATTACHED_PREFIX

MAX_TRAVEL_M = 0.005


def _points(scene, q: np.ndarray) -> np.ndarray:
    """The tool frame and, if a body is attached, its bounding-box corners, in the base frame (N, 3)."""
    robot = scene.robot
    pts = [robot.fk(q, "hand_grasping_frame").translation]
    for g in robot.collision_model.geometryObjects:
        if g.name.startswith(ATTACHED_PREFIX):
            frame = robot.fk(q, robot.model.frames[g.parentFrame].name)
            g.geometry.computeLocalAABB()
            lo, hi = np.asarray(g.geometry.aabb_local.min_), np.asarray(g.geometry.aabb_local.max_)
            M = frame * robot.model.frames[g.parentFrame].placement.inverse() * g.placement
            pts += [M.act(np.array([x, y, z])) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    return np.array(pts)


def dense_configurations(scene, positions: np.ndarray) -> list[np.ndarray]:
    """The trajectory's samples, subdivided (linearly in joint space) until no tool or object point moves more
    than MAX_TRAVEL_M between two consecutive configurations."""
    out = [positions[0]]
    for a, b in zip(positions, positions[1:]):
        m = 1
        while True:
            qs = [a + (b - a) * k / m for k in range(m + 1)]
            pts = [_points(scene, q) for q in qs]
            if max(float(np.max(np.linalg.norm(p1 - p0, axis=1))) for p0, p1 in zip(pts, pts[1:])) <= MAX_TRAVEL_M:
                break
            m *= 2
        out += qs[1:]
    return out


def dense_verdict(segment) -> tuple[bool, int]:
    """(any configuration in collision, configurations checked) for one planned segment, by exact per-configuration checks."""
    qs = dense_configurations(segment.scene, segment.trajectory.positions)
    return any(segment.scene.check(q).in_collision for q in qs), len(qs)
