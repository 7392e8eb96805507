"""The planner: for one requested action, run every check and build the ordered plan of atomic steps.

Each action (pick, place, open, heat, slice, fill, ...) is planned from the building blocks of a `Run`
(run.py): the copy of the home it works on, the checks so far, the arm's motions.
"""

from __future__ import annotations

import time

from ..objects import TwinObject
from ..thermal import thermal_check
from ..world import World
from . import geometry as G
from .actions import Chosen, FeasibilityResult, Step, TaskRequest
from .reach import Reach
from .run import Run, Stop

PAYLOAD_KG = 3.0  # TIAGo's arm payload (without the end effector)


class Planner:
    """Feasibility of household tasks on a World's homes, for the home's robot (a Robot-class object)."""

    def __init__(self, world: World, *, reach: Reach | None = None, payload_kg: float = PAYLOAD_KG,
                 robot_id: str | None = None) -> None:
        self.world = world
        self.reach = reach or Reach()
        self.payload_kg = payload_kg
        self.robot_id = robot_id

    def feasibility(self, home: str, action: str, object: str, *, appliance: str | None = None,
                    receptacle: str | None = None, tool: str | None = None, source: str | None = None,
                    allow_base_motion: bool = True) -> FeasibilityResult:
        """Whether the robot can do `action` on `object` now; the plan, the chosen objects and every check."""
        request = TaskRequest(action, object, appliance=appliance, receptacle=receptacle, tool=tool, source=source)
        return self.evaluate(home, request, allow_base_motion=allow_base_motion)

    def evaluate(self, home: str, request: TaskRequest, *, allow_base_motion: bool = True,
                 objects: dict[str, TwinObject] | None = None) -> FeasibilityResult:
        """feasibility of a TaskRequest; objects: plan on these instead of the home's current objects."""
        t0 = time.perf_counter()
        run = _ActionRun(self, home, request, allow_base_motion, objects)
        try:
            run.go()
        except Stop:
            pass
        return run.result((time.perf_counter() - t0) * 1000)


class _ActionRun(Run):
    """A run that plans its request's action (one method per action)."""

    def go(self) -> None:
        """Plan the request's action, then shut what the plan opened."""
        o = self.o(self.req.object)
        getattr(self, f"_a_{self.req.action}")(o)
        self._tidy()

    # --- actions -------------------------------------------------------------------------------
    def _a_pick(self, o: TwinObject) -> None:
        if self.held == o.id:
            self.require("state", "held", False, f"{o.id} is already in the hand", o.id)
        self._pick(o)

    def _a_place(self, o: TwinObject) -> None:
        r = self.o(self.req.receptacle)  # type: ignore[arg-type]
        self.chosen["receptacle"] = Chosen(r.id, "requested")
        self._place_into(o, r)
        if self.is_a(r, "Openable") and r.id in self.opened:
            self._close(self.o(r.id))

    def _a_open(self, o: TwinObject, target: bool = True) -> None:
        verb = "open" if target else "close"
        self.require("functional", "openable", self.is_a(o, "Openable"),
                     f"{o.id} is a {o.cls}, which is {'' if self.is_a(o, 'Openable') else 'not '}Openable", o.id)
        now = o.state.get("isOpen")
        self.require("state", "is_open", now is not target,
                     f"{o.id} is already {'open' if now else 'closed'}" if now is target
                     else f"{o.id} is {'open' if now else 'closed'}", o.id)
        if self.held is not None and self.held != o.id:
            self.check("state", "hand_free", True, f"the hand holds {self.held}; the handle is worked with it held", o.id)
        if target:
            self._container_access(o)
        self._reach("handle", self.o(o.id))
        self.do(Step(verb, o.id))

    def _a_close(self, o: TwinObject) -> None:
        self._a_open(o, target=False)

    def _a_toggle_on(self, o: TwinObject, target: bool = True) -> None:
        verb = "toggle_on" if target else "toggle_off"
        self.require("functional", "toggleable", self.is_a(o, "Toggleable"),
                     f"{o.id} is a {o.cls}, which is {'' if self.is_a(o, 'Toggleable') else 'not '}Toggleable", o.id)
        now = o.state.get("isToggledOn")
        self.require("state", "is_toggled_on", now is not target,
                     f"{o.id} is already {'on' if now else 'off'}" if now is target else f"{o.id} is {'on' if now else 'off'}",
                     o.id)
        if target and self.is_a(o, "Openable") and self.is_a(o, "Heatable") and o.state.get("isOpen"):
            self.check("state", "door_closed", True, f"{o.id}'s door is open: close it before switching on", o.id)
            self._close(o)
        self._reach("handle", self.o(o.id))
        self.do(Step(verb, o.id))

    def _a_toggle_off(self, o: TwinObject) -> None:
        self._a_toggle_on(o, target=False)

    def _a_heat(self, o: TwinObject, mode: str = "heat") -> None:
        patient, agent_cls = ("CanBeHeated", "Heatable") if mode == "heat" else ("CanBeCooled", "Coolable")
        self.check("functional", "can_be_" + ("heated" if mode == "heat" else "cooled"), self.is_a(o, patient),
                   f"{o.id} is a {o.cls}, which is {'' if self.is_a(o, patient) else 'not '}{patient}", o.id)
        goal = "Hot" if mode == "heat" else "Cold"
        temp = o.state.get("temperature")
        self.check("state", "temperature", temp != goal,
                   f"{o.id} is already {goal}" if temp == goal else f"{o.id} is {temp or 'of unknown temperature'}", o.id)
        self.gate()
        candidates = [a for a in self.objects.values() if self.is_a(a, agent_cls) and a.id != o.id]
        candidates.sort(key=lambda a: a.id)
        a = self._choose("appliance", self.req.appliance, candidates, o,
                         lambda a: thermal_check(self.onto, o, a, mode),  # type: ignore[arg-type]
                         "heating appliance" if mode == "heat" else "cooling appliance")
        rule = self.onto.thermal_rule(a.cls)
        if self.is_a(a, "Toggleable") and a.state.get("isToggledOn") and mode == "heat":
            self.check("state", "appliance_off", True, f"{a.id} is running: switch it off before opening it", a.id)
            self._reach("handle", a)
            self.do(Step("toggle_off", a.id))
        inside = G.container_of(self.onto, self.objects, o)
        under = G.support_of(self.objects, o)
        if self.held != o.id and ((inside is not None and inside.id == a.id)
                                  or (rule is not None and rule.placement == "onTopOf" and under is not None and under.id == a.id)):
            self.check("state", "placed", True, f"{o.id} is already {'in' if rule and rule.placement == 'inside' else 'on'} {a.id}", o.id)
        else:
            self._place_into(o, a)
        a = self.o(a.id)
        if self.is_a(a, "Openable") and a.state.get("isOpen"):
            self._close(a)
        a = self.o(a.id)
        if self.is_a(a, "Toggleable"):
            if not a.state.get("isToggledOn"):
                self._reach("handle", a)
                self.do(Step("toggle_on", a.id))
            else:
                self.check("state", "appliance_on", True, f"{a.id} is already on", a.id)

    def _a_cool(self, o: TwinObject) -> None:
        self._a_heat(o, mode="cool")

    def _a_slice(self, o: TwinObject) -> None:
        self.check("functional", "sliceable", self.is_a(o, "Sliceable"),
                   f"{o.id} is a {o.cls}, which is {'' if self.is_a(o, 'Sliceable') else 'not '}Sliceable", o.id)
        sliced = o.state.get("isSliced") is True
        self.check("state", "sliced", not sliced, f"{o.id} is already sliced" if sliced else f"{o.id} is whole", o.id)
        c = G.container_of(self.onto, self.objects, o)
        on_surface = c is None and self.held != o.id
        self.check("state", "on_surface", on_surface,
                   f"{o.id} stands on {self._where(o) or 'the floor'}" if on_surface else
                   (f"{o.id} is in the hand" if self.held == o.id else
                    f"{o.id} is inside {c.id}: take it out onto a surface first (place {o.id} on a table)"), o.id)
        self.gate()
        tools = sorted((t for t in self.objects.values() if self.is_a(t, "CuttingTool")), key=lambda t: t.id)

        def judge(t: TwinObject) -> tuple[bool, str]:
            if not self.is_a(t, "CuttingTool"):
                return False, f"{t.id} is a {t.cls}, which is not a CuttingTool"
            if not self.is_a(t, "Pickable"):
                return False, f"{t.id} is a CuttingTool but not Pickable"
            return True, f"{t.id} is a {t.cls} (CuttingTool)"
        tool = self._choose("tool", self.req.tool, tools, o, judge, "cutting tool")
        start = tool
        self._pick(tool)
        self._reach("slice", o, G.grasp_target(o))
        self.do(Step("slice", o.id, {"tool": tool.id}))
        self._put_back(self.o(tool.id), start)

    def _a_fill(self, o: TwinObject) -> None:
        self.check("functional", "fillable", self.is_a(o, "Fillable"),
                   f"{o.id} is a {o.cls}, which is {'' if self.is_a(o, 'Fillable') else 'not '}Fillable", o.id)
        filled = o.state.get("isFilled") is True
        self.check("state", "filled", not filled,
                   f"{o.id} is already filled with {o.state.get('fillLiquid', 'something')}" if filled
                   else f"{o.id} is empty", o.id)
        self.gate()

        def judge(s: TwinObject) -> tuple[bool, str]:
            if s.id == o.id:
                return False, f"{o.id} cannot fill itself"
            if self.is_a(s, "Faucet"):
                return True, f"{s.id} is a Faucet (water)"
            if s.state.get("isFilled") is True and self.is_a(s, "Pickable"):
                return True, f"{s.id} holds {s.state.get('fillLiquid', 'liquid')} and can be poured"
            if s.state.get("isFilled") is True:
                return False, f"{s.id} holds {s.state.get('fillLiquid', 'liquid')} but cannot be picked up to pour"
            return False, f"{s.id} is not a liquid source (no faucet, not a filled container)"
        pool = [s for s in self.objects.values()
                if s.id != o.id and (self.is_a(s, "Faucet") or s.state.get("isFilled") is True)]

        def preference(s: TwinObject) -> tuple:
            # a faucet first, then an open vessel standing in the open, then closed or shut-away ones; nearest first
            shut = G.container_of(self.onto, self.objects, s) is not None
            return (not self.is_a(s, "Faucet"), s.state.get("isOpen") is False, shut, self._dist(s, o), s.id)
        src = self._choose("source", self.req.source, pool, o, judge,
                           "liquid source (a faucet or a filled vessel to pour from)", order=preference)
        if self.is_a(src, "Faucet"):
            sinks = [s for s in self.objects.values() if self.is_a(s, "Sink")]
            sinks.sort(key=lambda s: self._dist(s, src))
            self.require("functional", "sink", bool(sinks) and self._dist(sinks[0], src) < 0.8,
                         f"{sinks[0].id} lies beneath {src.id}" if sinks and self._dist(sinks[0], src) < 0.8
                         else f"no sink beneath {src.id} to hold {o.id}", src.id)
            self._place_into(o, sinks[0])
            self._reach("handle", self.o(src.id))
            self.do(Step("toggle_on", src.id, {"fills": [o.id]}))
            self.do(Step("toggle_off", src.id))
            return
        start = src
        self._container_access(o)
        self._pick(self.o(src.id))
        if self.is_a(src, "Openable") and self.o(src.id).state.get("isOpen") is False:
            # a carton's cap is opened in the hand; not modelled kinematically
            self.check("state", "open_first", True, f"{src.id} is closed: open it in the hand before pouring", src.id)
            self.do(Step("open", src.id))
        held = self.o(src.id)
        above = (o.pose.x, o.pose.y, o.pose.z + o.size.z + 0.05, o.pose.yaw)  # the vessel held just above the opening
        self._reach("pour", o, G.grasp_target(held, above))
        self.do(Step("pour", src.id, {"into": o.id}))
        self._put_back(self.o(src.id), start)
