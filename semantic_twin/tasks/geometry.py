"""The twin's objects as geometry for the planner: collision boxes, floor footprints, free spots, contact points."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kinematics.collision import WorldObstacle
from kinematics.grasp_poses import BASE_RADIUS_M, BasePose, GraspObject
from kinematics.receptacle import opening_heading, receptacle_walls

from ..codec import Room
from ..objects import Pose, Size, TwinObject
from ..ontology import Ontology
from ..relations import Box, is_inside, rests_on


@functools.lru_cache(maxsize=4096)
def box_of(pose: Pose, size: Size) -> Box:
    """relations.Box with its construction memoised (poses and sizes are frozen, so hashable)."""
    return Box(pose, size)


OBSTACLE_RADIUS_M = 1.6  # only boxes this close to the base can touch the arm (reach < 1 m)
SPOT_GRID_M = 0.03
SPOT_MARGIN_M = 0.01
HANDLE_OFFSET_M = 0.02  # a handle or button stands this far out of the object's face
HANDLE_MAX_Z_M = 1.1
DEFAULT_CLOSED_FRACTION = 0.85  # usable share of a closed receptacle's box without a thermal rule (cabinet, safe)


def as_grasp_object(o: TwinObject) -> GraspObject:
    """The one GraspObject builder: o's box (bottom centre, yaw, size)."""
    return GraspObject(o.id, o.pose.x, o.pose.y, o.pose.z, o.pose.yaw, (o.size.x, o.size.y, o.size.z))


def walls(onto: Ontology, r: TwinObject, towards: tuple[float, float]) -> list[WorldObstacle]:
    """A closed-cavity receptacle (a microwave, a fridge) as its walls around the cavity and its open door,
    the opening on the face looking most towards `towards` (world x, y)."""
    inner = interior(onto, r)
    if inner.max_height is None:
        raise ValueError(f"{r.id} has an open top: no walls to model")
    return receptacle_walls(r.id, as_grasp_object(r).world_T_center(), (r.size.x, r.size.y, r.size.z),
                            (2 * inner.half_x, 2 * inner.half_y, inner.max_height),
                            np.array([towards[0] - r.pose.x, towards[1] - r.pose.y]),
                            door=onto.is_a(r.cls, "Openable"))


def as_obstacle(o: TwinObject) -> WorldObstacle:
    c, s = math.cos(o.pose.yaw), math.sin(o.pose.yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    centre = np.array([o.pose.x, o.pose.y, o.pose.z + 0.5 * o.size.z])
    return WorldObstacle(o.id, pin.SE3(R, centre), (o.size.x, o.size.y, o.size.z))


def obstacles(objects: Mapping[str, TwinObject], exclude: Iterable[str], around: tuple[float, float],
              radius: float = OBSTACLE_RADIUS_M) -> list[WorldObstacle]:
    """Every object's box (but the excluded ones) whose footprint comes within `radius` of `around`."""
    skip = set(exclude)
    out = []
    for oid, o in sorted(objects.items()):
        if oid in skip:
            continue
        b = box_of(o.pose, o.size)
        dx = max(b.lo[0] - around[0], around[0] - b.hi[0], 0.0)
        dy = max(b.lo[1] - around[1], around[1] - b.hi[1], 0.0)
        if math.hypot(dx, dy) <= radius:
            out.append(as_obstacle(o))
    return out


def floor_footprints(objects: Mapping[str, TwinObject], exclude: Iterable[str], height: float,
                     around: tuple[float, float] | None = None, radius: float = 1.5) -> list[WorldObstacle]:
    """Boxes the base could drive into: objects below the robot's height that stand on the floor (or on nothing).

    Objects resting on or inside another one (per the twin's derived relations) are left out: their
    support's box already covers the floor under them. With `around`, only footprints within `radius`.
    """
    skip = set(exclude)
    out = []
    for oid, o in sorted(objects.items()):
        if oid in skip or o.pose.z >= height or o.relations.on_top_of is not None or o.relations.inside is not None:
            continue
        if around is not None:
            b = box_of(o.pose, o.size)
            dx = max(b.lo[0] - around[0], around[0] - b.hi[0], 0.0)
            dy = max(b.lo[1] - around[1], around[1] - b.hi[1], 0.0)
            if math.hypot(dx, dy) > radius:
                continue
        out.append(as_obstacle(o))
    return out


def in_rooms(rooms: Iterable[Room], x: float, y: float, margin: float = BASE_RADIUS_M) -> bool:
    """Whether a base disc at (x, y) lies within some room's floor bounds (True if no room has bounds)."""
    bounded = [r for r in rooms if r.bounds is not None]
    if not bounded:
        return True
    for r in bounded:
        x0, y0, x1, y1 = r.bounds  # type: ignore[misc]
        if x0 + margin <= x <= x1 - margin and y0 + margin <= y <= y1 - margin:
            return True
    return False


def container_of(onto: Ontology, objects: Mapping[str, TwinObject], o: TwinObject) -> TwinObject | None:
    """The smallest receptacle whose box holds o's box, from the current geometry."""
    b = box_of(o.pose, o.size)
    best: tuple[float, TwinObject] | None = None
    for oid, other in objects.items():
        if oid == o.id or not onto.is_a(other.cls, "Receptacle"):
            continue
        ob = box_of(other.pose, other.size)
        if is_inside(b, ob) and (best is None or ob.volume < best[0]):
            best = (ob.volume, other)
    return best[1] if best else None


def support_of(objects: Mapping[str, TwinObject], o: TwinObject) -> TwinObject | None:
    """The object whose top face o stands on, from the current geometry."""
    b = box_of(o.pose, o.size)
    best: tuple[float, TwinObject] | None = None
    for oid, other in objects.items():
        if oid == o.id:
            continue
        ob = box_of(other.pose, other.size)
        if rests_on(b, ob) and (best is None or ob.z1 > best[0]):
            best = (ob.z1, other)
    return best[1] if best else None


def resting_on(objects: Mapping[str, TwinObject], o: TwinObject) -> list[TwinObject]:
    """Objects standing on o's top face."""
    b = box_of(o.pose, o.size)
    return [other for oid, other in sorted(objects.items())
            if oid != o.id and rests_on(box_of(other.pose, other.size), b)]


# --- receptacles --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Interior:
    """The usable part of a receptacle in its own frame: half extents, floor height, height limit (None: open top)."""

    placement: str  # "inside" or "onTopOf"
    half_x: float
    half_y: float
    floor_z: float
    max_height: float | None
    single: bool  # holds one object at a time (a thermal appliance's cavity)
    why: str


def interior(onto: Ontology, r: TwinObject) -> Interior:
    """How objects go into or onto a receptacle: a thermal rule's cavity, a closed box, an open container or a surface."""
    rule = onto.thermal_rule(r.cls)
    sx, sy, sz = r.size.x, r.size.y, r.size.z
    if rule is not None and rule.placement == "inside":
        f = rule.interior_fraction
        heater = onto.is_a(r.cls, "Heatable")  # a microwave or oven heats one thing at a time; a fridge holds many
        return Interior("inside", sx * f / 2, sy * f / 2, r.pose.z + sz * (1 - f) / 2, sz * f, heater,
                        f"rule {rule.agent_class}: inside, cavity {f:g} of the box" + (", one object" if heater else ""))
    if rule is not None or onto.is_a(r.cls, "Furniture") or onto.is_a(r.cls, "Plate"):
        return Interior("onTopOf", sx / 2, sy / 2, r.pose.z + sz, None, False, f"a {r.cls} holds objects on its top")
    if onto.is_a(r.cls, "Openable"):
        f = DEFAULT_CLOSED_FRACTION
        return Interior("inside", sx * f / 2, sy * f / 2, r.pose.z + sz * (1 - f) / 2, sz * f, False,
                        f"a closed {r.cls}: inside, {f:g} of the box")
    wall = 0.05
    return Interior("inside", sx * (1 - wall) / 2, sy * (1 - wall) / 2, r.pose.z + sz * wall, None, False,
                    f"an open {r.cls}: inside, open top")


@dataclass(frozen=True)
class Spot:
    x: float
    y: float
    z: float
    yaw: float


def find_spot(onto: Ontology, objects: Mapping[str, TwinObject], o: TwinObject, r: TwinObject,
              prefer: tuple[float, float] | None = None) -> tuple[Spot | None, str, dict]:
    """A free pose for o in/on r (upright, turned about z only), or None with the reason (too big / occupied)."""
    inner = interior(onto, r)
    data = {"interior_m": [round(2 * inner.half_x, 3), round(2 * inner.half_y, 3),
                           None if inner.max_height is None else round(inner.max_height, 3)],
            "object_m": [o.size.x, o.size.y, o.size.z], "placement": inner.placement}
    fits = []
    for turn in (0.0, math.pi / 2):
        hx, hy = (o.size.x / 2, o.size.y / 2) if turn == 0.0 else (o.size.y / 2, o.size.x / 2)
        if hx <= inner.half_x and hy <= inner.half_y and (inner.max_height is None or o.size.z <= inner.max_height):
            fits.append((turn, hx, hy))
    dims = " x ".join(f"{v:.2f}" for v in data["interior_m"] if v is not None)
    if not fits:
        return None, (f"{o.id} ({o.size.x:.2f} x {o.size.y:.2f} x {o.size.z:.2f} m) does not fit "
                      f"{'in' if inner.placement == 'inside' else 'on'} {r.id} ({dims} m; {inner.why})"), data
    others = [x for x in objects.values() if x.id not in (o.id, r.id)]
    c, s = math.cos(r.pose.yaw), math.sin(r.pose.yaw)
    occupants = []
    for x in others:
        b = box_of(x.pose, x.size)
        rb = box_of(r.pose, r.size)
        if (inner.placement == "inside" and is_inside(b, rb)) or (inner.placement == "onTopOf" and rests_on(b, rb)):
            occupants.append(x)
    data["occupants"] = [x.id for x in occupants]
    if inner.single and occupants:
        return None, f"{r.id} is occupied: {', '.join(x.id for x in occupants)} already inside ({inner.why})", data
    # occupants' footprints in r's frame, as rectangles (their own yaw relative to r)
    rects = []
    for x in occupants:
        dx, dy = x.pose.x - r.pose.x, x.pose.y - r.pose.y
        u, v = c * dx + s * dy, -s * dx + c * dy
        rel = x.pose.yaw - r.pose.yaw
        ex = abs(math.cos(rel)) * x.size.x / 2 + abs(math.sin(rel)) * x.size.y / 2
        ey = abs(math.sin(rel)) * x.size.x / 2 + abs(math.cos(rel)) * x.size.y / 2
        rects.append((u, v, ex, ey))
    pu = pv = 0.0
    if prefer is not None:
        dx, dy = prefer[0] - r.pose.x, prefer[1] - r.pose.y
        pu, pv = c * dx + s * dy, -s * dx + c * dy
    best = None
    for turn, hx, hy in fits:
        nu = int((inner.half_x - hx) / SPOT_GRID_M)
        nv = int((inner.half_y - hy) / SPOT_GRID_M)
        for i in range(-nu, nu + 1):
            for j in range(-nv, nv + 1):
                u, v = i * SPOT_GRID_M, j * SPOT_GRID_M
                if any(abs(u - ru) < hx + ex + SPOT_MARGIN_M and abs(v - rv) < hy + ey + SPOT_MARGIN_M
                       for ru, rv, ex, ey in rects):
                    continue
                # a thermal cavity is filled at its centre; elsewhere the spot nearest the robot is easiest to reach
                cost = math.hypot(u, v) if inner.single or prefer is None else math.hypot(u - pu, v - pv)
                if best is None or cost < best[0]:
                    best = (cost, u, v, turn)
    if best is None:
        return None, f"{r.id} is occupied: no free {o.size.x:.2f} x {o.size.y:.2f} m spot left beside {', '.join(x.id for x in occupants)}", data
    _, u, v, turn = best
    spot = Spot(r.pose.x + c * u - s * v, r.pose.y + s * u + c * v, inner.floor_z,
                math.atan2(math.sin(r.pose.yaw + turn), math.cos(r.pose.yaw + turn)))
    data["spot"] = [round(spot.x, 3), round(spot.y, 3), round(spot.z, 3), round(spot.yaw, 3)]
    return spot, (f"{o.id} fits {'in' if inner.placement == 'inside' else 'on'} {r.id} ({dims} m; {inner.why})"
                  + (f", beside {', '.join(x.id for x in occupants)}" if occupants else "")), data


def handle_point(device: TwinObject, base: BasePose) -> GraspObject:
    """The contact point (door handle, button) of a device as seen from a base pose: on the face towards the base."""
    c, s = math.cos(device.pose.yaw), math.sin(device.pose.yaw)
    dx, dy = base.x - device.pose.x, base.y - device.pose.y
    u, v = c * dx + s * dy, -s * dx + c * dy
    hx, hy = device.size.x / 2, device.size.y / 2
    # the face whose outward normal points most towards the base
    if abs(u) / hx >= abs(v) / hy:
        pu, pv = math.copysign(hx + HANDLE_OFFSET_M, u), max(-hy, min(hy, v)) * 0.5
    else:
        pu, pv = max(-hx, min(hx, u)) * 0.5, math.copysign(hy + HANDLE_OFFSET_M, v)
    z0, z1 = device.pose.z, device.pose.z + device.size.z
    z = min(max(0.5 * (z0 + z1), z0 + 0.03), min(z1 - 0.03, HANDLE_MAX_Z_M))
    if device.size.z < FLAT_M:  # a lid (book, laptop) is lifted at its edge, from just above the support
        z = z0 + FLAT_GRASP_Z_M
    d = 0.04
    return GraspObject(f"{device.id}.handle", device.pose.x + c * pu - s * pv, device.pose.y + s * pu + c * pv,
                       z - d / 2, 0.0, (d, d, d))


FLAT_M = 0.05  # objects lower than this lie flat (knife, plate, book): the side grasp is raised above them
FLAT_GRASP_Z_M = 0.06


def grasp_target(o: TwinObject, pose: tuple[float, float, float, float] | None = None) -> GraspObject:
    """The grasp target for o (its box at its pose or at the given x, y, z, yaw).

    The side grasp closes the fingers 0.06–0.13 m above the object's bottom; a flat object (lower than
    FLAT_M) is raised to a 2·FLAT_GRASP_Z_M box, a stand-in for the top grasp the package does not offer:
    the fingers then close on that box, not on the flat object itself (docs/feasibility.md, Limitations).
    """
    x, y, z, yaw = pose if pose is not None else (o.pose.x, o.pose.y, o.pose.z, o.pose.yaw)
    box = as_grasp_object(o)
    h = box.size_xyz[2] if box.size_xyz[2] >= FLAT_M else 2 * FLAT_GRASP_Z_M
    return dataclasses.replace(box, x=x, y=y, z=z, yaw=yaw, size_xyz=(box.size_xyz[0], box.size_xyz[1], h))


def opening(r: TwinObject, towards: tuple[float, float]) -> float:
    """World yaw into a walled receptacle's opening (`walls`, same face)."""
    return opening_heading(as_grasp_object(r).world_T_center(), (r.size.x, r.size.y, r.size.z),
                           np.array([towards[0] - r.pose.x, towards[1] - r.pose.y]))
