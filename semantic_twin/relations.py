"""Spatial relations (onTopOf, inside, near) computed from object boxes, with a grid index."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Iterable

from .objects import Pose, Relations, Size

SUPPORT_TOL_M = 0.02  # base within 2 cm of a top surface counts as resting on it
INSIDE_TOL_M = 0.01
NEAR_M = 0.5  # gap between boxes at most this is "near"
CELL_M = 2.0


class Box:
    """An object's bounding box in the home frame: oriented footprint, z range, world-aligned bounds."""

    __slots__ = ("pose", "size", "corners", "z0", "z1", "lo", "hi", "volume", "_c", "_s", "_hx", "_hy")

    def __init__(self, pose: Pose, size: Size) -> None:
        self.pose, self.size = pose, size
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        hx, hy = size.x / 2, size.y / 2
        self._c, self._s, self._hx, self._hy = c, s, hx, hy
        self.corners = tuple((pose.x + c * dx - s * dy, pose.y + s * dx + c * dy)
                             for dx, dy in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)))
        xs = [p[0] for p in self.corners]
        ys = [p[1] for p in self.corners]
        self.lo, self.hi = (min(xs), min(ys)), (max(xs), max(ys))
        self.z0, self.z1 = pose.z, pose.z + size.z
        self.volume = size.x * size.y * size.z

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Box) and (self.pose, self.size) == (other.pose, other.size)

    def __hash__(self) -> int:
        return hash((self.pose, self.size))

    def contains_xy(self, x: float, y: float, tol: float = 0.0) -> bool:
        """Whether the point lies in the oriented footprint, grown by `tol`."""
        dx, dy = x - self.pose.x, y - self.pose.y
        u, v = self._c * dx + self._s * dy, -self._s * dx + self._c * dy
        return abs(u) <= self._hx + tol and abs(v) <= self._hy + tol

    def gap(self, other: Box) -> float:
        """Distance between the two boxes' world-aligned bounds (0 when they overlap)."""
        dx = max(other.lo[0] - self.hi[0], self.lo[0] - other.hi[0], 0.0)
        dy = max(other.lo[1] - self.hi[1], self.lo[1] - other.hi[1], 0.0)
        dz = max(other.z0 - self.z1, self.z0 - other.z1, 0.0)
        return math.sqrt(dx * dx + dy * dy + dz * dz)


def rests_on(a: Box, b: Box) -> bool:
    """Whether box `a` stands on the top face of box `b`."""
    return abs(a.z0 - b.z1) <= SUPPORT_TOL_M and b.contains_xy(a.pose.x, a.pose.y)


def is_inside(a: Box, b: Box) -> bool:
    """Whether box `a` lies entirely within box `b`."""
    t = INSIDE_TOL_M
    # The world-aligned bounds test is necessary for containment and cheap; the oriented one decides.
    return (a.z0 >= b.z0 - t and a.z1 <= b.z1 + t and a.volume < b.volume
            and a.lo[0] >= b.lo[0] - t and a.lo[1] >= b.lo[1] - t and a.hi[0] <= b.hi[0] + t and a.hi[1] <= b.hi[1] + t
            and all(b.contains_xy(x, y, t) for x, y in a.corners))


def holds(host: Box, b: Box) -> bool:
    """Whether box `b` rests on or lies inside box `host`: the one "is carried by" rule of the twin."""
    return is_inside(b, host) or rests_on(b, host)


class SpatialIndex:
    """Uniform grid over the floor plane: which object boxes may touch a region."""

    def __init__(self) -> None:
        self._cells: dict[tuple[int, int], set[str]] = defaultdict(set)
        self._boxes: dict[str, Box] = {}

    def __len__(self) -> int:
        return len(self._boxes)

    def box(self, oid: str) -> Box:
        return self._boxes[oid]

    @staticmethod
    def _cells_of(lo: tuple[float, float], hi: tuple[float, float], margin: float) -> Iterable[tuple[int, int]]:
        i0, j0 = math.floor((lo[0] - margin) / CELL_M), math.floor((lo[1] - margin) / CELL_M)
        i1, j1 = math.floor((hi[0] + margin) / CELL_M), math.floor((hi[1] + margin) / CELL_M)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                yield i, j

    def put(self, oid: str, box: Box) -> None:
        self.remove(oid)
        self._boxes[oid] = box
        for cell in self._cells_of(box.lo, box.hi, 0.0):
            self._cells[cell].add(oid)

    def remove(self, oid: str) -> None:
        old = self._boxes.pop(oid, None)
        if old is not None:
            for cell in self._cells_of(old.lo, old.hi, 0.0):
                self._cells[cell].discard(oid)

    def around(self, box: Box, margin: float = NEAR_M) -> set[str]:
        """Ids whose boxes may lie within `margin` of `box`."""
        out: set[str] = set()
        for cell in self._cells_of(box.lo, box.hi, margin):
            out |= self._cells.get(cell, set())
        return out


def _centre_distance(a: Box, b: Box) -> float:
    return math.hypot(a.pose.x - b.pose.x, a.pose.y - b.pose.y)


def relations_of(oid: str, box: Box, index: SpatialIndex, is_receptacle: Callable[[str], bool]) -> Relations:
    """onTopOf, inside and near of one object against the boxes in the index (itself excluded).

    Ties are broken by a fixed rule, never by iteration order: the support is the highest top
    face, the container the smallest receptacle; among equals, the one whose centre is nearest
    the object's (in the floor plane), then the smallest id.
    """
    support: tuple[float, float, str] | None = None  # (-top z, distance, id): the smallest wins
    container: tuple[float, float, str] | None = None  # (volume, distance, id)
    near: list[tuple[float, str]] = []
    for other in index.around(box):
        if other == oid:
            continue
        ob = index.box(other)
        g = box.gap(ob)
        if g > NEAR_M:
            continue  # neither near nor touching, as inside and on top of need
        if is_inside(box, ob):
            if is_receptacle(other):
                key = (ob.volume, _centre_distance(box, ob), other)
                if container is None or key < container:
                    container = key
            continue
        if rests_on(box, ob):
            key = (-ob.z1, _centre_distance(box, ob), other)
            if support is None or key < support:
                support = key
            continue
        if holds(box, ob):
            continue  # the reverse relation, not nearness
        near.append((g, other))
    return Relations(
        on_top_of=support[2] if support else None,
        inside=container[2] if container else None,
        near=tuple(sorted(o for _, o in near)),
    )
