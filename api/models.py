"""Pydantic shapes of the REST API: what writes accept (unknown fields → 422, NaN/inf refused) and what reads return."""

from __future__ import annotations

from typing import Any, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, StrictBool

from semantic_twin.objects import MIN_SIZE_M

StateValue = Union[StrictBool, float, str]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, populate_by_name=True, strict=True)


class PoseIn(_In):
    x: float = Field(description="m, home frame")
    y: float = Field(description="m, home frame")
    z: float = Field(0.0, description="m, bottom face of the bounding box")
    yaw: float = Field(0.0, description="rad about z")


class PosePatch(_In):
    """A pose change: the coordinates not given keep their current values."""

    x: Optional[float] = Field(None, description="m, home frame; kept if absent")
    y: Optional[float] = Field(None, description="m, home frame; kept if absent")
    z: Optional[float] = Field(None, description="m, bottom face of the bounding box; kept if absent")
    yaw: Optional[float] = Field(None, description="rad about z; kept if absent")




class SizeIn(_In):
    x: float = Field(ge=MIN_SIZE_M, description="m")
    y: float = Field(ge=MIN_SIZE_M, description="m")
    z: float = Field(ge=MIN_SIZE_M, description="m")


class RelationsIn(_In):
    onTopOf: Optional[str] = None
    inside: Optional[str] = None
    near: list[str] = []


class _Derived(_In):
    """Fields of the read shape that the twin derives; accepted so a GET answer can be sent back, and ignored."""

    types: Optional[list[str]] = Field(None, description="derived, ignored on write")
    affordances: Optional[list[str]] = Field(None, description="derived, ignored on write")
    relations: Optional[RelationsIn] = Field(None, description="derived from geometry, ignored on write")
    canBeHeatedBy: Optional[list[str]] = Field(None, description="derived, ignored on write")
    canBeCooledBy: Optional[list[str]] = Field(None, description="derived, ignored on write")


class ObjectIn(_Derived):
    """A new object: the REST read shape, of which id, class, pose and size are required."""

    model_config = ConfigDict(json_schema_extra={"examples": [{
        "id": "cup9", "class": "Cup", "pose": {"x": 3.0, "y": -3.3, "z": 0.75, "yaw": 0.0},
        "size": {"x": 0.08, "y": 0.08, "z": 0.1}, "state": {"isFilled": False}, "label": "blue cup"}]})
    id: str = Field(min_length=1, max_length=128)
    cls: str = Field(alias="class", min_length=1, max_length=128)
    pose: PoseIn
    size: SizeIn
    state: dict[str, StateValue] = {}
    mass: Optional[float] = Field(None, gt=0, description="kg")
    material: Optional[str] = Field(None, max_length=128)
    room: Optional[str] = Field(None, max_length=128)
    label: Optional[str] = Field(None, max_length=1000)


class ObjectPatch(_Derived):
    """Changes to an object: any of pose, size, state (merged into the current states), mass, material, room, label.

    `id` and `class` may be present (e.g. a GET answer sent back) but must equal the object's own.
    """

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"pose": {"x": 1.07, "y": -3.6}, "state": {"isFilled": True}}]})
    id: Optional[str] = Field(None, max_length=128)
    cls: Optional[str] = Field(None, alias="class", max_length=128)
    pose: Optional[PosePatch] = None
    size: Optional[SizeIn] = None
    state: Optional[dict[str, StateValue]] = None
    mass: Optional[float] = Field(None, gt=0, description="kg")
    material: Optional[str] = Field(None, max_length=128)
    room: Optional[str] = Field(None, max_length=128)
    label: Optional[str] = Field(None, max_length=1000)


# --- read shapes (documentation; handlers return pre-serialised JSON) ---------------------------
class Pose(BaseModel):
    x: float
    y: float
    z: float
    yaw: float


class Size(BaseModel):
    x: float
    y: float
    z: float


class Relations(BaseModel):
    onTopOf: Optional[str]
    inside: Optional[str]
    near: list[str]


class ObjectOut(BaseModel):
    model_config = ConfigDict(populate_by_name=True)

    id: str
    cls: str = Field(alias="class")
    label: Optional[str]
    types: list[str]
    affordances: list[str]
    pose: Pose
    size: Size
    mass: Optional[float]
    material: Optional[str]
    state: dict[str, Any]
    relations: Relations
    room: Optional[str]
    canBeHeatedBy: list[str]
    canBeCooledBy: list[str]


class ObjectsPage(BaseModel):
    home: str
    total: int = Field(description="matches before limit/offset")
    objects: list[ObjectOut]


class AgentsOut(BaseModel):
    home: str
    object: str
    appliances: list[ObjectOut]


class ThermalPair(BaseModel):
    object: ObjectOut
    appliances: list[ObjectOut]


class ThermalOut(BaseModel):
    home: str
    items: list[ThermalPair]


class ClosedReceptacle(BaseModel):
    object: ObjectOut
    contents: list[ObjectOut]


class ClosedReceptaclesOut(BaseModel):
    home: str
    items: list[ClosedReceptacle]


class ContentsOut(BaseModel):
    home: str
    object: str
    contents: list[ObjectOut]


class CheckOut(BaseModel):
    home: str
    object: str
    appliance: str
    mode: str
    possible: bool
    reason: str


class RoomOut(BaseModel):
    id: str
    cls: str = Field(alias="class")
    label: Optional[str]
    bounds: Optional[list[float]]


class HomeOut(BaseModel):
    id: str
    label: Optional[str]
    rooms: list[RoomOut]
    objects: int


class HomesOut(BaseModel):
    default: str
    homes: list[str]


class HealthOut(BaseModel):
    status: str
    store: str
    homes: int


class ErrorOut(BaseModel):
    error: str
    detail: Any


class UpdateOut(BaseModel):
    home: str
    changed: list[str]
