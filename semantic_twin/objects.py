"""Plain value types of the world model: poses, sizes and twin objects."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from .errors import InvalidGeometryError, InvalidIdError

# A home is at most a few hundred metres across, and nothing in it is larger than a house;
# values beyond these are typos or unit mistakes (cm for m), not geometry.
MAX_COORD_M = 1000.0
MAX_SIZE_M = 50.0
MIN_SIZE_M = 1e-4  # 0.1 mm: below it a box is a rounding artefact, not an object (1e-320 was accepted)
MAX_MASS_KG = 10000.0

ID_PATTERN = r"^[A-Za-z][A-Za-z0-9_\-]{0,127}$"  # the one pattern of home, room and object ids
_ID = re.compile(ID_PATTERN)


def check_id(value: str, what: str = "object id") -> str:
    """Return `value` if it is a valid id (letter first, then letters, digits, '_' or '-')."""
    if not isinstance(value, str) or not _ID.match(value):
        raise InvalidIdError(f"invalid {what} {value!r}: use 1-128 letters, digits, '_' or '-', starting with a letter")
    return value


def _finite(name: str, value: Any, limit: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidGeometryError(f"{name} must be a number, not {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InvalidGeometryError(f"{name} must be finite, not {v}")
    if abs(v) > limit:
        raise InvalidGeometryError(f"{name} = {v} is outside ±{limit} (metres expected)")
    return v


@dataclass(frozen=True)
class Pose:
    """Pose of an object in its home: centre of its bounding box's bottom face (m) and yaw about z (rad)."""

    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "z"):
            object.__setattr__(self, name, _finite(f"pose.{name}", getattr(self, name), MAX_COORD_M))
        yaw = _finite("pose.yaw", self.yaw, 1e3)
        object.__setattr__(self, "yaw", math.atan2(math.sin(yaw), math.cos(yaw)))


@dataclass(frozen=True)
class Size:
    """Extent of an object's bounding box along its own x, y, z axes (m)."""

    x: float
    y: float
    z: float

    def __post_init__(self) -> None:
        for name in ("x", "y", "z"):
            v = _finite(f"size.{name}", getattr(self, name), MAX_SIZE_M)
            if v < MIN_SIZE_M:
                raise InvalidGeometryError(f"size.{name} must be at least {MIN_SIZE_M} m (0.1 mm), not {v}")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class Relations:
    """Spatial relations of one object, computed from geometry."""

    on_top_of: str | None = None
    inside: str | None = None
    near: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {"onTopOf": self.on_top_of, "inside": self.inside, "near": list(self.near)}


@dataclass(frozen=True)
class TwinObject:
    """One object of a home as the world model knows it."""

    id: str
    cls: str
    pose: Pose
    size: Size
    state: dict[str, Any] = field(default_factory=dict)
    mass_kg: float | None = None
    material: str | None = None
    room: str | None = None
    label: str | None = None
    types: tuple[str, ...] = ()
    affordances: tuple[str, ...] = ()
    relations: Relations = Relations()
    heated_by: tuple[str, ...] = ()
    cooled_by: tuple[str, ...] = ()

    def with_(self, **changes: Any) -> TwinObject:
        """A copy with some fields changed (the fields are already validated, so no re-validation)."""
        unknown = changes.keys() - self.__dict__.keys()
        if unknown:
            raise TypeError(f"TwinObject has no field {sorted(unknown)[0]!r}")
        new = object.__new__(TwinObject)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new

    def as_dict(self) -> dict[str, Any]:
        """The object as JSON-ready data (the REST shape)."""
        return {
            "id": self.id,
            "class": self.cls,
            "label": self.label,
            "types": list(self.types),
            "affordances": list(self.affordances),
            "pose": {"x": self.pose.x, "y": self.pose.y, "z": self.pose.z, "yaw": self.pose.yaw},
            "size": {"x": self.size.x, "y": self.size.y, "z": self.size.z},
            "mass": self.mass_kg,
            "material": self.material,
            "state": dict(self.state),
            "relations": self.relations.as_dict(),
            "room": self.room,
            "canBeHeatedBy": list(self.heated_by),
            "canBeCooledBy": list(self.cooled_by),
        }


    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TwinObject:
        """The inverse of `as_dict` (e.g. for an object received over the REST API)."""
        rel = d.get("relations") or {}
        pose, size = d["pose"], d["size"]
        return cls(
            id=d["id"], cls=d["class"],
            pose=Pose(pose["x"], pose["y"], pose.get("z", 0.0), pose.get("yaw", 0.0)),
            size=Size(size["x"], size["y"], size["z"]),
            state=dict(d.get("state") or {}), mass_kg=d.get("mass"), material=d.get("material"),
            room=d.get("room"), label=d.get("label"), types=tuple(d.get("types") or ()),
            affordances=tuple(d.get("affordances") or ()),
            relations=Relations(rel.get("onTopOf"), rel.get("inside"), tuple(rel.get("near") or ())),
            heated_by=tuple(d.get("canBeHeatedBy") or ()), cooled_by=tuple(d.get("canBeCooledBy") or ()),
        )


def check_mass(value: Any) -> float | None:
    """Validate a mass in kg (None means unknown)."""
    if value is None:
        return None
    v = _finite("mass", value, MAX_MASS_KG)
    if v <= 0:
        raise InvalidGeometryError(f"mass must be positive, not {v}")
    return v
