"""The live robots' part boxes in one home (base, torso, arm links, hand, head): what `near` sees of them."""

from __future__ import annotations

from collections.abc import Mapping

from .objects import TwinObject
from .relations import NEAR_M, Box, SpatialIndex

PART_SEP = "/"  # part keys are "<robot>/<part>": ids cannot contain "/", so a key never names an object


class RobotParts:
    """The live robots' part boxes in one home: a spatial index of their own, keyed "<robot>/<part>"."""

    def __init__(self) -> None:
        self.index = SpatialIndex()
        self.by_robot: dict[str, dict[str, Box]] = {}

    def __len__(self) -> int:
        return len(self.index)

    def place(self, rid: str, parts: Mapping[str, Box]) -> dict[str, Box]:
        """Pose a robot's parts (empty: remove them); returns the boxes they replace."""
        before = self.by_robot.pop(rid, {})
        for part in before:
            self.index.remove(f"{rid}{PART_SEP}{part}")
        if parts:
            self.by_robot[rid] = dict(parts)
            for part, box in parts.items():
                self.index.put(f"{rid}{PART_SEP}{part}", box)
        return before

    def near_robots(self, box: Box, exclude: str | None = None) -> set[str]:
        """Robots with some part within NEAR_M of `box`."""
        out: set[str] = set()
        for key in self.index.around(box):
            rid = key.split(PART_SEP, 1)[0]
            if rid != exclude and rid not in out and self.index.box(key).gap(box) <= NEAR_M:
                out.add(rid)
        return out

    def near_parts(self, rid: str, index: SpatialIndex, objects: Mapping[str, TwinObject]) -> dict[str, list[str]]:
        """For each part of a robot, the objects of `index` within NEAR_M of it (the robot itself excluded)."""
        return {part: sorted(oid for oid in index.around(box) if oid != rid and oid in objects
                             and index.box(oid).gap(box) <= NEAR_M)
                for part, box in self.by_robot.get(rid, {}).items()}
