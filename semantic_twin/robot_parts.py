"""The live robots' part boxes in one home (base, torso, arm links, hand, head): what `near` sees of them."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .objects import Pose, Size, TwinObject
from .relations import NEAR_M, Box, SpatialIndex


class PartBox(Box):
    """A world-aligned box (yaw 0: a robot part's, or the one around them), built without an oriented box's trigonometry."""

    __slots__ = ()

    def __init__(self, pose: Pose, size: Size) -> None:  # the fields Box.__init__ sets, for yaw 0
        self.pose, self.size = pose, size
        hx, hy = size.x / 2, size.y / 2
        x0, y0, x1, y1 = pose.x - hx, pose.y - hy, pose.x + hx, pose.y + hy
        self._c, self._s, self._hx, self._hy = 1.0, 0.0, hx, hy
        self.corners = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        self.lo, self.hi = (x0, y0), (x1, y1)
        self.z0, self.z1 = pose.z, pose.z + size.z
        self.volume = size.x * size.y * size.z


class RobotParts:
    """Each live robot's part boxes and the box around them all (robots are few: no grid of their own)."""

    def __init__(self) -> None:
        self.by_robot: dict[str, dict[str, Box]] = {}
        self._around: dict[str, Box] = {}  # per robot, the world-aligned box holding every part
        self._bounds: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # per robot, its parts' lower and upper corners

    def __len__(self) -> int:
        return len(self.by_robot)

    def place(self, rid: str, parts: Mapping[str, Box]) -> dict[str, Box]:
        """Pose a robot's parts (empty: remove them); returns the boxes they replace."""
        before = self.by_robot.pop(rid, {})
        self._around.pop(rid, None)
        self._bounds.pop(rid, None)
        if parts:
            self.by_robot[rid] = dict(parts)
            self._around[rid] = enclosing(parts.values())
            self._bounds[rid] = bounds(parts.values())
        return before

    def around(self, rid: str) -> Box | None:
        """The box holding every part of the robot (None: not posed)."""
        return self._around.get(rid)

    def near(self, rid: str, box: Box) -> bool:
        """Whether some part of the robot is within NEAR_M of `box`."""
        around = self._around.get(rid)
        if around is None or around.gap(box) > NEAR_M:
            return False
        return any(p.gap(box) <= NEAR_M for p in self.by_robot[rid].values())

    def gaps(self, rid: str, boxes: Sequence[Box]) -> list[float]:
        """For each box, its gap to the robot's nearest part (`Box.gap`, all parts at once; inf if not posed)."""
        if rid not in self._bounds or not boxes:
            return [float("inf")] * len(boxes)
        lo, hi = self._bounds[rid]
        blo, bhi = bounds(boxes)
        d = np.maximum(np.maximum(blo[:, None, :] - hi[None], lo[None] - bhi[:, None, :]), 0.0)
        return np.sqrt((d * d).sum(axis=2)).min(axis=1).tolist()

    def near_robots(self, box: Box, exclude: str | None = None) -> set[str]:
        """Robots with some part within NEAR_M of `box`."""
        return {rid for rid in self.by_robot if rid != exclude and self.near(rid, box)}

    def near_parts(self, rid: str, index: SpatialIndex, objects: Mapping[str, TwinObject]) -> dict[str, list[str]]:
        """For each part of a robot, the objects of `index` within NEAR_M of it (the robot itself excluded)."""
        around = self._around.get(rid)
        if around is None:
            return {}
        close = [oid for oid in index.around(around) if oid != rid and oid in objects
                 and around.gap(index.box(oid)) <= NEAR_M]
        return {part: sorted(oid for oid in close if index.box(oid).gap(box) <= NEAR_M)
                for part, box in self.by_robot[rid].items()}


def bounds(boxes: Iterable[Box]) -> tuple[np.ndarray, np.ndarray]:
    """The world-aligned lower and upper corners (n × 3: x, y, z) of boxes."""
    bs = list(boxes)
    return (np.array([(b.lo[0], b.lo[1], b.z0) for b in bs]), np.array([(b.hi[0], b.hi[1], b.z1) for b in bs]))


def enclosing(boxes: Iterable[Box]) -> Box:
    """The world-aligned box holding every box given."""
    bs = list(boxes)
    x0, y0 = min(b.lo[0] for b in bs), min(b.lo[1] for b in bs)
    x1, y1 = max(b.hi[0] for b in bs), max(b.hi[1] for b in bs)
    z0, z1 = min(b.z0 for b in bs), max(b.z1 for b in bs)
    return PartBox(Pose((x0 + x1) / 2, (y0 + y1) / 2, z0), Size(x1 - x0, y1 - y0, z1 - z0))
