"""What each atomic step does to the home: state, pose and (through geometry) relation changes.

The planner runs these on its working copy so that later checks see earlier steps (a door it opened,
where the robot now stands, what it holds); the simulator runs the same functions and then lets a
forked World re-derive relations and thermal links from the new poses.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from typing import Any

from ..objects import Pose, TwinObject
from ..ontology import Ontology
from ..relations import holds
from ..thermal import thermal_check
from .actions import FeasibilityError, Step
from .geometry import box_of

CARRY_GAP_M = 0.0  # a held object rides on top of the robot's bounding box (so the twin reads it as onTopOf the robot)


def set_state(onto: Ontology, o: TwinObject, **changes: Any) -> TwinObject:
    """o with the given states set, silently skipping states its class does not have."""
    state = dict(o.state)
    for name, value in changes.items():
        domain = onto.state_domains.get(name)
        if domain is not None and onto.is_a(o.cls, domain):
            state[name] = value
    return o.with_(state=state)


def carried_pose(robot: TwinObject) -> Pose:
    """Where a held object is kept in the twin: centred on top of the robot's box."""
    return Pose(robot.pose.x, robot.pose.y, robot.pose.z + robot.size.z + CARRY_GAP_M, robot.pose.yaw)


def held_object(objects: Mapping[str, TwinObject]) -> str | None:
    """The id of the object the robot holds (isPickedUp true), if any."""
    return next((oid for oid, o in sorted(objects.items()) if o.state.get("isPickedUp") is True), None)


def contained(objects: Mapping[str, TwinObject], host: TwinObject) -> list[TwinObject]:
    """Objects inside or resting on `host`, from the current geometry."""
    hb = box_of(host.pose, host.size)
    out = []
    for oid, o in sorted(objects.items()):
        if oid == host.id:
            continue
        b = box_of(o.pose, o.size)
        if holds(hb, b):
            out.append(o)
    return out


def _thermal(onto: Ontology, objects: MutableMapping[str, TwinObject], agent: TwinObject, mode: str) -> list[str]:
    changed = []
    for o in contained(objects, agent):
        if thermal_check(onto, o, agent, mode)[0]:  # type: ignore[arg-type]
            objects[o.id] = set_state(onto, o, temperature="Hot" if mode == "heat" else "Cold")
            changed.append(o.id)
    return changed


def apply_step(onto: Ontology, objects: MutableMapping[str, TwinObject], step: Step, robot_id: str | None) -> set[str]:
    """Apply one step's effects to `objects` in place; return the ids it changed."""
    a = step.action
    changed: set[str] = set()
    if a == "move_base":
        if robot_id is None:
            raise FeasibilityError("move_base needs a robot in the home")
        robot = objects[robot_id]
        objects[robot_id] = robot = robot.with_(pose=Pose(step.args["x"], step.args["y"], robot.pose.z, step.args["yaw"]))
        changed.add(robot_id)
        held = held_object(objects)
        if held is not None:
            objects[held] = objects[held].with_(pose=carried_pose(robot))
            changed.add(held)
        return changed
    oid = step.object
    if oid is None or oid not in objects:
        raise FeasibilityError(f"step {a} names no known object ({oid!r})")
    o = objects[oid]
    if a == "open":
        objects[oid] = set_state(onto, o, isOpen=True, openness=1.0)
    elif a == "close":
        objects[oid] = set_state(onto, o, isOpen=False, openness=0.0)
        if onto.is_a(o.cls, "Coolable") and not onto.is_a(o.cls, "Toggleable"):
            changed |= set(_thermal(onto, objects, objects[oid], "cool"))  # a fridge cools what it holds once shut
    elif a == "toggle_on":
        objects[oid] = set_state(onto, o, isToggledOn=True)
        if onto.is_a(o.cls, "Heatable"):
            changed |= set(_thermal(onto, objects, objects[oid], "heat"))
        if onto.is_a(o.cls, "Coolable"):
            changed |= set(_thermal(onto, objects, objects[oid], "cool"))
        if onto.is_a(o.cls, "Faucet"):
            for f in step.args.get("fills", ()):
                objects[f] = set_state(onto, objects[f], isFilled=True, fillLiquid="Water")
                changed.add(f)
    elif a == "toggle_off":
        objects[oid] = set_state(onto, o, isToggledOn=False)
    elif a == "pick":
        if robot_id is None:
            raise FeasibilityError("pick needs a robot in the home")
        o = set_state(onto, o, isPickedUp=True)
        objects[oid] = o.with_(pose=carried_pose(objects[robot_id]), room=None)
    elif a == "place":
        args = step.args
        o = set_state(onto, o, isPickedUp=False)
        objects[oid] = o.with_(pose=Pose(args["x"], args["y"], args["z"], args.get("yaw", 0.0)), room=None)
    elif a == "slice":
        objects[oid] = set_state(onto, o, isSliced=True)
    elif a == "pour":
        target = step.args["into"]
        liquid = o.state.get("fillLiquid")
        objects[target] = set_state(onto, objects[target], isFilled=True,
                                    **({"fillLiquid": liquid} if liquid else {}))
        changed.add(target)
    else:
        raise FeasibilityError(f"unknown step action {a!r}")
    changed.add(oid)
    return changed
