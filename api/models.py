"""Pydantic shapes of the REST API: what writes accept (unknown fields → 422, NaN/inf refused) and what reads return."""

from __future__ import annotations

from typing import Any, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, StrictBool

from semantic_twin.objects import MIN_SIZE_M

from .robot_models import RobotStateOut

StateValue = Union[StrictBool, float, str]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, populate_by_name=True, strict=True)


_HOME_FRAME = "m, in the home frame (the map frame of the home's robots)"


class PoseIn(_In):
    """Where an object stands: the centre of its bounding box's bottom face and its heading."""

    x: float = Field(description=f"x of the bottom face's centre, {_HOME_FRAME}")
    y: float = Field(description=f"y of the bottom face's centre, {_HOME_FRAME}")
    z: float = Field(0.0, description="height of the bounding box's bottom face above the floor, m (0: on the floor)")
    yaw: float = Field(0.0, description="heading: rotation about the home's vertical z axis, rad")


class PosePatch(_In):
    """A pose change: the coordinates not given keep their current values."""

    x: Optional[float] = Field(None, description=f"new x of the bottom face's centre, {_HOME_FRAME}; kept if absent")
    y: Optional[float] = Field(None, description=f"new y of the bottom face's centre, {_HOME_FRAME}; kept if absent")
    z: Optional[float] = Field(None, description="new height of the bottom face above the floor, m; kept if absent")
    yaw: Optional[float] = Field(None, description="new heading about the vertical z axis, rad; kept if absent")


class SizeIn(_In):
    """The extent of an object's bounding box along its own axes."""

    x: float = Field(ge=MIN_SIZE_M, description="extent along the object's own x axis (yaw 0: the home's x), m")
    y: float = Field(ge=MIN_SIZE_M, description="extent along the object's own y axis, m")
    z: float = Field(ge=MIN_SIZE_M, description="height of the bounding box, m")


_ON_TOP_OF = "id of the object this one rests on (derived from geometry), null if none"
_INSIDE = "id of the receptacle this one is inside (derived from geometry), null if none"
_NEAR = "ids of the objects whose bounding boxes are within 0.5 m of this one's (derived)"


class RelationsIn(_In):
    """Spatial relations as a GET answers them: accepted on write and ignored (they are derived)."""

    onTopOf: Optional[str] = Field(None, description=_ON_TOP_OF)
    inside: Optional[str] = Field(None, description=_INSIDE)
    near: list[str] = Field([], description=_NEAR)


class _Derived(_In):
    """Fields of the read shape that the twin derives; accepted so a GET answer can be sent back, and ignored."""

    types: Optional[list[str]] = Field(None, description="derived (the class and its superclasses), ignored on write")
    affordances: Optional[list[str]] = Field(None, description="derived (what the class affords), ignored on write")
    relations: Optional[RelationsIn] = Field(None, description="derived from geometry, ignored on write")
    canBeHeatedBy: Optional[list[str]] = Field(None, description="derived (appliances that can heat it), ignored on write")
    canBeCooledBy: Optional[list[str]] = Field(None, description="derived (appliances that can cool it), ignored on write")


_STATE = ("state variables by name (e.g. isOpen, isFilled, openness 0–1, temperature); each must be one "
          "the class has (GET /objects/{oid} lists an object's)")


class ObjectIn(_Derived):
    """A new object: the REST read shape, of which id, class, pose and size are required."""

    model_config = ConfigDict(json_schema_extra={"examples": [{
        "id": "cup9", "class": "Cup", "pose": {"x": 3.0, "y": -3.3, "z": 0.75, "yaw": 0.0},
        "size": {"x": 0.08, "y": 0.08, "z": 0.1}, "state": {"isFilled": False}, "label": "blue cup"}]})
    id: str = Field(min_length=1, max_length=128, description="object id, unique in the home (letter first, then "
                                                               "letters, digits, '_' or '-')")
    cls: str = Field(alias="class", min_length=1, max_length=128, description="ontology class name, e.g. Cup, Fridge")
    pose: PoseIn = Field(description="where the object stands")
    size: SizeIn = Field(description="the bounding box's extent")
    state: dict[str, StateValue] = Field({}, description=_STATE + "; absent ones take the class's defaults")
    mass: Optional[float] = Field(None, gt=0, description="mass, kg")
    material: Optional[str] = Field(None, max_length=128, description="what it is made of, e.g. Ceramic, Metal")
    room: Optional[str] = Field(None, max_length=128, description="id of its room (default: the room whose "
                                                                   "floor rectangle holds the pose)")
    label: Optional[str] = Field(None, max_length=1000, description="human-readable name")


class ObjectPatch(_Derived):
    """Changes to an object: any of pose, size, state (merged into the current states), mass, material, room, label.

    `id` and `class` may be present (e.g. a GET answer sent back) but must equal the object's own.
    """

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"pose": {"x": 1.07, "y": -3.6}, "state": {"isFilled": True}}]})
    id: Optional[str] = Field(None, max_length=128, description="must equal the path's object id if given")
    cls: Optional[str] = Field(None, alias="class", max_length=128,
                               description="must equal the object's class if given (a class cannot change)")
    pose: Optional[PosePatch] = Field(None, description="new pose; coordinates not given are kept")
    size: Optional[SizeIn] = Field(None, description="new bounding box extent (all three axes)")
    state: Optional[dict[str, StateValue]] = Field(None, description=_STATE + "; merged into the current ones")
    mass: Optional[float] = Field(None, gt=0, description="new mass, kg")
    material: Optional[str] = Field(None, max_length=128, description="new material, e.g. Ceramic")
    room: Optional[str] = Field(None, max_length=128, description="id of its new room")
    label: Optional[str] = Field(None, max_length=1000, description="new human-readable name")


# --- read shapes (documentation; handlers return pre-serialised JSON) ---------------------------
class Pose(BaseModel):
    """Where an object stands: the centre of its bounding box's bottom face and its heading."""

    x: float = Field(description=f"x of the bottom face's centre, {_HOME_FRAME}")
    y: float = Field(description=f"y of the bottom face's centre, {_HOME_FRAME}")
    z: float = Field(description="height of the bottom face above the floor, m")
    yaw: float = Field(description="heading about the vertical z axis, rad")


class Size(BaseModel):
    """The extent of an object's bounding box along its own axes."""

    x: float = Field(description="extent along the object's own x axis, m")
    y: float = Field(description="extent along the object's own y axis, m")
    z: float = Field(description="height of the bounding box, m")


class Relations(BaseModel):
    """Spatial relations, derived from the objects' geometry on every write."""

    onTopOf: Optional[str] = Field(description=_ON_TOP_OF)
    inside: Optional[str] = Field(description=_INSIDE)
    near: list[str] = Field(description=_NEAR)


class ObjectOut(BaseModel):
    """An object as the twin knows it: what was written plus what the ontology and geometry derive."""

    model_config = ConfigDict(populate_by_name=True)

    id: str = Field(description="object id, unique in its home")
    cls: str = Field(alias="class", description="ontology class name as written, e.g. Cup")
    label: Optional[str] = Field(description="human-readable name, null if none")
    types: list[str] = Field(description="the class and every superclass the reasoner infers, e.g. Cup, Container")
    affordances: list[str] = Field(description="what the object affords by its types, e.g. Heatable, Openable")
    pose: Pose = Field(description="where it stands")
    size: Size = Field(description="its bounding box's extent")
    mass: Optional[float] = Field(description="mass, kg; null if unknown")
    material: Optional[str] = Field(description="what it is made of; null if unknown")
    state: dict[str, Any] = Field(description="every state variable of its class by name (booleans such as isOpen, "
                                              "openness 0–1, temperature Cold/RoomTemp/Hot, …)")
    relations: Relations = Field(description="spatial relations derived from geometry")
    room: Optional[str] = Field(description="id of its room, null if in none")
    canBeHeatedBy: list[str] = Field(description="ids of the appliances that can heat it now")
    canBeCooledBy: list[str] = Field(description="ids of the appliances that can cool it now")


_HOME = "id of the home answered about"


class ObjectsPage(BaseModel):
    """A page of the objects matching the filters, ordered by id."""

    home: str = Field(description=_HOME)
    total: int = Field(description="how many objects match, before limit/offset")
    objects: list[ObjectOut] = Field(description="the matching objects from `offset`, at most `limit`")


class AgentsOut(BaseModel):
    """The appliances that can heat (or cool) one object."""

    home: str = Field(description=_HOME)
    object: str = Field(description="id of the object asked about")
    appliances: list[ObjectOut] = Field(description="the appliances that can do it, ordered by id")


class ThermalPair(BaseModel):
    """An object and the appliances that can heat (or cool) it."""

    object: ObjectOut = Field(description="the object")
    appliances: list[ObjectOut] = Field(description="the appliances that can heat (or cool) it")


class ThermalOut(BaseModel):
    """Every object some appliance can heat (or cool)."""

    home: str = Field(description=_HOME)
    items: list[ThermalPair] = Field(description="one entry per such object, ordered by the object's id")


class ClosedReceptacle(BaseModel):
    """A closed receptacle and what it holds."""

    object: ObjectOut = Field(description="the closed receptacle")
    contents: list[ObjectOut] = Field(description="the objects inside it")


class ClosedReceptaclesOut(BaseModel):
    """Every openable receptacle that is closed."""

    home: str = Field(description=_HOME)
    items: list[ClosedReceptacle] = Field(description="one entry per closed receptacle")


class ContentsOut(BaseModel):
    """What a receptacle holds."""

    home: str = Field(description=_HOME)
    object: str = Field(description="id of the receptacle asked about")
    contents: list[ObjectOut] = Field(description="the objects inside it")


class CheckOut(BaseModel):
    """Whether an appliance can heat (or cool) an object, and the rule that decides it."""

    home: str = Field(description=_HOME)
    object: str = Field(description="id of the object to heat or cool")
    appliance: str = Field(description="id of the appliance asked about")
    mode: str = Field(description="heat or cool")
    possible: bool = Field(description="true if the appliance can do it now")
    reason: str = Field(description="the rule that decided, with the numbers it compared")


class RoomOut(BaseModel):
    """A room of a home."""

    model_config = ConfigDict(populate_by_name=True)

    id: str = Field(description="room id, unique in the home")
    cls: str = Field(alias="class", description="ontology class of the room, e.g. Kitchen")
    label: Optional[str] = Field(description="human-readable name, null if none")
    bounds: Optional[list[float]] = Field(description="floor rectangle [min x, min y, max x, max y], m, home frame; "
                                                      "null if not given")


class HomeOut(BaseModel):
    """A home: its label, rooms and how many objects it holds."""

    id: str = Field(description="home id")
    label: Optional[str] = Field(description="human-readable name, null if none")
    rooms: list[RoomOut] = Field(description="the home's rooms")
    objects: int = Field(description="how many objects the home holds")


class HomesOut(BaseModel):
    """The homes a caller may see."""

    default: str = Field(description="the home the endpoints without `/homes/{home}` address")
    homes: list[str] = Field(description="ids of the homes in the store (a scoped token: its own)")


class HealthOut(BaseModel):
    """Whether the service and its store answer."""

    status: str = Field(description="ok, or degraded when the store does not answer")
    store: str = Field(description="the store's type (EmbeddedStore, RemoteStore, …), or the error when degraded")
    homes: int = Field(description="how many homes the store holds (0 when degraded)")


class ErrorOut(BaseModel):
    """Every error answer (4xx, 5xx)."""

    error: str = Field(description="the error's type name, e.g. UnknownObjectError (the Python client maps it back)")
    detail: Any = Field(description="a message saying what was wrong and how to fix it")


class UpdateOut(BaseModel):
    """What a SPARQL update changed."""

    home: str = Field(description="id of the home graph the update changed")
    changed: list[str] = Field(description="ids of the objects it added, changed or removed")


# --- events and history -----------------------------------------------------------------------
class EventOut(BaseModel):
    """One committed change of a home."""

    seq: int = Field(description="the event's number in the home, increasing by one per commit")
    time: float = Field(description="when it was committed, epoch seconds")
    source: str = Field(description="who wrote it: rest, python, sparql, robot or task")
    objects: dict[str, Optional[ObjectOut]] = Field(description="object id → the object after the change, "
                                                                "null if removed")
    robots: dict[str, RobotStateOut] = Field(description="robot id → its state after the change")


class EventsPage(BaseModel):
    """A page of a home's events in seq order."""

    home: str = Field(description=_HOME)
    events: list[EventOut] = Field(description="the events after `after`, at most `limit`")
    last_seq: int = Field(description="the seq of the last event on the page (`after` if none): pass it as "
                                      "`after` for the next page")


class VersionOut(BaseModel):
    """One recorded version of an object."""

    time: float = Field(description="when it was committed, epoch seconds")
    seq: int = Field(description="the event that wrote it")
    object: Optional[ObjectOut] = Field(description="the object as it was then, null if removed")


class HistoryOut(BaseModel):
    """Every recorded version of an object in a time range."""

    home: str = Field(description=_HOME)
    object: str = Field(description="id of the object")
    versions: list[VersionOut] = Field(description="its versions, oldest first")
