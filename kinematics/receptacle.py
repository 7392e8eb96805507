"""A closed receptacle as obstacles (walls around its cavity, the open door) and the heading into its opening."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pinocchio as pin

from kinematics.collision import WorldObstacle
from kinematics.errors import InvalidArgumentError
from kinematics.robot import as_se3


def _opening_face(R: np.ndarray, size_xyz: Sequence[float], open_towards: np.ndarray) -> tuple[int, float]:
    """(axis 0/1, sign) of the box's side face that open_towards (world xy, from the centre) exits through."""
    local = R.T @ np.array([open_towards[0], open_towards[1], 0.0])
    axis = 0 if abs(local[0]) / size_xyz[0] >= abs(local[1]) / size_xyz[1] else 1
    return axis, 1.0 if local[axis] >= 0 else -1.0


def opening_heading(world_T_box: pin.SE3, size_xyz: Sequence[float], open_towards: np.ndarray) -> float:
    """World yaw pointing into the receptacle through the opening `receptacle_walls` leaves (its inward normal)."""
    R = as_se3(world_T_box).rotation
    axis, sign = _opening_face(R, size_xyz, open_towards)
    inward = -sign * R[:, axis]
    return math.atan2(inward[1], inward[0])


def receptacle_walls(name: str, world_T_box: pin.SE3, size_xyz: tuple[float, float, float],
                     inner_xyz: tuple[float, float, float], open_towards: np.ndarray, *,
                     door: bool = True, door_thickness_m: float = 0.02) -> list[WorldObstacle]:
    """A closed receptacle's box (centre world_T_box, outer size) as walls around its cavity (inner size,
    centred), open on the side face the direction `open_towards` (world xy) leaves the box through (the face
    `geometry.handle_point` puts a handle on); with door, the open
    door as a panel hinged at that face's left edge (seen from outside), swung 90° out.
    """
    R = as_se3(world_T_box).rotation
    c = as_se3(world_T_box).translation
    outer, inner = np.asarray(size_xyz, dtype=float), np.asarray(inner_xyz, dtype=float)
    if np.any(inner <= 0) or np.any(inner >= outer):
        raise InvalidArgumentError(f"receptacle {name!r}: the cavity must lie inside the box")
    axis, sign = _opening_face(R, outer, open_towards)
    walls = []
    wall = 0.5 * (outer - inner)
    for a in range(3):
        for s in (-1.0, 1.0):
            if a == axis and s == sign:
                continue  # the opening
            size = outer.copy()
            size[a] = wall[a]
            centre = np.zeros(3)
            centre[a] = s * (0.5 * outer[a] - 0.5 * wall[a])
            walls.append(WorldObstacle(f"{name}.wall{'xyz'[a]}{'+' if s > 0 else '-'}", pin.SE3(R, c + R @ centre),
                                       tuple(size)))
    if door:
        other = 1 - axis
        normal = np.zeros(3)
        normal[axis] = sign
        side = np.zeros(3)
        # the left edge seen from outside, looking in along -normal: left = up × (-normal)
        side[other] = np.cross(np.array([0.0, 0.0, 1.0]), -normal)[other]
        width = outer[other]
        centre = normal * (0.5 * outer[axis] + 0.5 * width) + side * (0.5 * width + 0.5 * door_thickness_m)
        size = np.zeros(3)
        size[axis], size[other], size[2] = width, door_thickness_m, outer[2]
        walls.append(WorldObstacle(f"{name}.door", pin.SE3(R, c + R @ centre), tuple(size)))
    return walls

