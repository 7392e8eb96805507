"""One evaluation of a request in progress, and the building blocks every action's plan is made of.

A run works on a copy of the home's objects and applies each step's effects as it goes (see effects.py),
so later checks see what earlier steps did: the microwave it opened, where the base now stands, what
the hand holds. Its building blocks: the kinematic check of an arm motion (moving the base when the
current pose fails), opening and closing, picking, placing into a receptacle, choosing an object for a
role. TIAGo has one arm: a receptacle is opened before the object is picked, and containers the plan
opened are shut again once the hand is free.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from kinematics.grasp import GraspPlan
from kinematics.grasp_poses import BasePose, GraspObject, Hold

from ..errors import UnknownObjectError
from ..objects import TwinObject
from . import geometry as G
from .actions import Check, Chosen, FeasibilityResult, Step, TaskRequest
from .effects import apply_step, held_object
from .reach import Motion, ReachResult

if TYPE_CHECKING:
    from .plan import Planner


class Stop(Exception):
    """A blocking check failed: the plan ends here."""


class Run:
    """The checks, steps, chosen objects and arm state of one request being planned on a copy of a home."""

    def __init__(self, planner: Planner, home: str, request: TaskRequest, allow_base_motion: bool,
                 objects: dict[str, TwinObject] | None) -> None:
        self.p = planner
        self.world = planner.world
        self.onto = planner.world.ontology
        self.home = home
        self.req = request
        self.allow_moves = allow_base_motion
        self.rooms = planner.world.rooms(home)
        self.objects = dict(objects) if objects is not None else {o.id: o for o in planner.world.objects(home)}
        for oid in [request.object, *request.roles().values()]:
            if oid not in self.objects:
                raise UnknownObjectError(f"unknown object {oid!r} in home {home!r}")
        self.robot_id = planner.robot_id or self._find_robot()
        if planner.robot_id is not None and planner.robot_id not in self.objects:
            raise UnknownObjectError(f"unknown robot {planner.robot_id!r} in home {home!r}")
        self.checks: list[Check] = []
        self.steps: list[Step] = []
        self.chosen: dict[str, Chosen] = {}
        self.opened: list[str] = []  # containers this plan opened, to shut again
        self.proposed: dict[str, float] | None = None
        self.q_arm: Any = None  # the arm's configuration (None: kinematics.grasp_poses.READY_CONFIGURATION)
        self.hold: Hold | None = None  # how the hand holds the held object, from its pick
        self.pending: GraspPlan | None = None  # the checked arm motion of the next step
        self.motions: dict[int, GraspPlan] = {}
        self.opened_from: dict[str, tuple[float, float]] = {}  # receptacle → where the robot stood to open it
        self._pick_checked: set[str] = set()

    # --- bookkeeping ---------------------------------------------------------------------------
    def _find_robot(self) -> str | None:
        robots = [o for o in self.objects.values() if self.onto.is_a(o.cls, "Robot")]
        robots.sort(key=lambda o: (not self.onto.is_a(o.cls, "MobileManipulator"), o.id))
        return robots[0].id if robots else None

    def check(self, kind: str, name: str, passed: bool, reason: str, subject: str | None = None,
              blocking: bool = True, **data: Any) -> bool:
        self.checks.append(Check(kind, f"{kind}.{name}", passed, reason, subject, data, blocking))
        return passed

    def gate(self) -> None:
        if any(not c.passed and c.blocking for c in self.checks):
            raise Stop

    def require(self, kind: str, name: str, passed: bool, reason: str, subject: str | None = None, **data: Any) -> None:
        self.check(kind, name, passed, reason, subject, **data)
        if not passed:
            raise Stop

    def do(self, step: Step) -> None:
        if self.pending is not None:
            self.motions[len(self.steps)] = self.pending
            self.pending = None
        self.steps.append(step)
        apply_step(self.onto, self.objects, step, self.robot_id)

    def o(self, oid: str) -> TwinObject:
        return self.objects[oid]

    def is_a(self, o: TwinObject, cls: str) -> bool:
        return self.onto.is_a(o.cls, cls)

    @property
    def held(self) -> str | None:
        return held_object(self.objects)

    def result(self, elapsed_ms: float) -> FeasibilityResult:
        failed = next((c for c in self.checks if not c.passed and c.blocking), None)
        feasible = failed is None
        if feasible:
            reason = "feasible: " + (" → ".join(str(s) for s in self.steps) if self.steps else "nothing to do")
        else:
            reason = f"{failed.name}: {failed.reason}"
        # an infeasible answer carries no plan to execute; the steps planned before the failure stay visible
        return FeasibilityResult(self.home, self.req, feasible, reason, tuple(self.steps) if feasible else (),
                                 tuple(self.checks), dict(self.chosen), self.robot_id, elapsed_ms, self.proposed,
                                 () if feasible else tuple(self.steps), dict(self.motions) if feasible else {})

    def _dist(self, a: TwinObject, b: TwinObject) -> float:
        return math.hypot(a.pose.x - b.pose.x, a.pose.y - b.pose.y)

    # --- kinematics ----------------------------------------------------------------------------
    def _robot(self) -> TwinObject:
        if self.robot_id is None:
            self.require("kinematic", "robot", False, "no robot in the home: add a Robot (e.g. a Tiago) with its base pose")
        return self.o(self.robot_id)  # type: ignore[arg-type]

    def _live_arm(self, robot: TwinObject) -> Any:
        """The arm's joints from the robot's live state (None before any state message: a neutral seed)."""
        state = self.world.robot_state(self.home, robot.id)
        if state.time == 0.0:
            return None
        model = self.p.reach.robot
        torso = model.locked_configuration[model.full_model.joints[model.full_model.getJointId("torso_lift_joint")].idx_q]
        if abs(state.joints.get("torso_lift_joint", 0.0) - torso) > 0.01:
            return None  # the planning model's torso is fixed elsewhere: the live arm would be posed wrongly in it
        return np.array([state.joints[n] for n in model.joint_names])

    def _reach(self, purpose: str, subject: TwinObject, target: GraspObject | None = None,
               exclude: tuple[str, ...] = (), walls: tuple[TwinObject, ...] = ()) -> None:
        """Check the arm's motion to `target` (or subject's handle if None) from the current base; else move the base.

        purpose "grasp" plans the whole pick (the hand then holds subject), "place" the placement of the
        held object, anything else a touch (a handle, a button, a tool or vessel brought near). The arm
        starts where the previous motion left it; `walls`: receptacles modelled as walls and door
        (open towards the robot now) instead of as boxes.
        """
        robot = self._robot()
        base = BasePose(robot.pose.x, robot.pose.y, robot.pose.yaw)
        held = self.held
        skip = {robot.id, subject.id, *exclude, *([held] if held else []), *(w.id for w in walls)}
        box = G.container_of(self.onto, self.objects, subject) if target is None else None
        if box is not None and self.is_a(box, "Openable"):
            skip.add(box.id)  # a handle inside an open container: its box would swallow the hand
        target_at: Callable[[BasePose], GraspObject] = (lambda b: target) if target is not None \
            else (lambda b: G.handle_point(subject, b))
        kind = purpose if purpose in ("grasp", "place") else "touch"
        faces = {r.id: self.opened_from.get(r.id, (base.x, base.y)) for r in walls}
        heading = G.opening(walls[0], faces[walls[0].id]) if walls and kind != "touch" else None
        q_start = self.q_arm if self.q_arm is not None else self._live_arm(robot)  # a plan starts where the arm is
        motion = Motion(kind, q_start, self.hold if kind == "place" else None, heading)
        wall_boxes = [w for r in walls for w in G.walls(self.onto, r, faces[r.id])]

        def obstacles_at(b: BasePose) -> list:
            return G.obstacles(self.objects, skip, (b.x, b.y)) + wall_boxes

        what = {"grasp": "grasp", "place": "placing", "slice": "slicing", "pour": "pouring"}.get(purpose, "handle")
        r = self.p.reach.check(target_at(base), base, obstacles_at(base), motion)
        here = f"from the current base pose ({base.x:.2f}, {base.y:.2f}, yaw {base.yaw:.2f})"
        if r.ok:
            self.check("kinematic", purpose, True, f"{what} of {subject.id} {here}: {r.reason}", subject.id, **r.data)
            self._moved(r)
            return
        around = target_at(base) if target is not None else G.as_grasp_object(subject)
        furniture = G.floor_footprints(self.objects, {robot.id, *([held] if held else [])}, robot.size.z,
                                       around=(around.x, around.y), radius=1.3)
        found, stats = self.p.reach.search(
            target_at, around, furniture, base, obstacles_at,
            lambda x, y: G.in_rooms(self.rooms, x, y), motion)
        if found is None:
            extra = f"; last: {stats['last_reason']}" if "last_reason" in stats else ""
            self.require("kinematic", purpose, False,
                         f"{what} of {subject.id} {here}: {r.reason}; and no base pose works: {stats['candidates']} "
                         f"candidates clear of furniture, {stats['within_reach']} within reach, {stats['tried']} tried{extra}",
                         subject.id, **r.data, search=stats)
        b = found.base
        pose = {"x": round(b.x, 4), "y": round(b.y, 4), "yaw": round(b.yaw, 4)}
        travel = math.hypot(b.x - base.x, b.y - base.y)
        if not self.allow_moves:
            self.proposed = self.proposed or pose
            self.check("kinematic", "base_pose", True,
                       f"proposed base pose ({b.x:.2f}, {b.y:.2f}, yaw {b.yaw:.2f}), {travel:.2f} m away: {found.reason}",
                       subject.id, blocking=False, **pose, search=stats)
            self.require("kinematic", purpose, False, f"{what} of {subject.id} {here}: {r.reason} "
                         f"(base motion not allowed; a move to the proposed base pose makes it reachable)",
                         subject.id, **r.data)
        self.check("kinematic", f"{purpose}@current_base", False,
                   f"{what} of {subject.id} {here}: {r.reason}; the plan moves the base", subject.id,
                   blocking=False, **r.data)
        self.check("kinematic", "base_pose", True,
                   f"base pose ({b.x:.2f}, {b.y:.2f}, yaw {b.yaw:.2f}), {travel:.2f} m away, footprint clear of "
                   f"furniture, {stats['tried']} of {stats['within_reach']} in-reach candidates tried", subject.id,
                   **pose, search=stats)
        self.do(Step("move_base", None, pose))
        self.check("kinematic", purpose, True, f"{what} of {subject.id} from the new base pose: {found.reason}",
                   subject.id, **found.data)
        self._moved(found)

    def _moved(self, r: ReachResult) -> None:
        """The arm motion of the next step: where it leaves the arm and what the hand holds after it."""
        plan = r.plan
        self.pending = plan
        self.q_arm = plan.q_end
        if plan.kind in ("grasp", "place"):
            self.hold = plan.hold

    # --- building blocks -----------------------------------------------------------------------
    def _open(self, o: TwinObject, why: str) -> None:
        self.check("state", "open_first", True, f"{o.id} is closed: {why}", o.id)
        self._reach("handle", o)
        robot = self._robot()
        self.opened_from[o.id] = (robot.pose.x, robot.pose.y)  # its door opens on the face the robot worked
        self.do(Step("open", o.id))
        self.opened.append(o.id)

    def _close(self, o: TwinObject) -> None:
        self._reach("handle", o)
        self.do(Step("close", o.id))
        if o.id in self.opened:
            self.opened.remove(o.id)

    def _tidy(self) -> None:
        """Shut what the plan opened, once the hand is free (one arm)."""
        if self.held is None:
            for oid in list(reversed(self.opened)):
                o = self.o(oid)
                if o.state.get("isOpen"):
                    self.check("state", "close_after", True, f"{oid} was opened by this plan: close it again", oid)
                    self._close(o)

    def _container_access(self, o: TwinObject) -> TwinObject | None:
        """If o sits in a closed openable container, plan its opening; return the container."""
        c = G.container_of(self.onto, self.objects, o)
        if c is not None and self.is_a(c, "Openable") and c.state.get("isOpen") is False:
            if self.held is not None and self.held != o.id:
                self.require("state", "hand_free", False,
                             f"{o.id} is inside the closed {c.id}, and the hand holds {self.held}", o.id)
            self._open(c, f"{o.id} is inside it: open it first")
        return c

    def _pick_checks(self, o: TwinObject) -> None:
        if o.id in self._pick_checked:
            return
        self._pick_checked.add(o.id)
        self.check("functional", "pickable", self.is_a(o, "Pickable"),
                   f"{o.id} is a {o.cls}, which is {'' if self.is_a(o, 'Pickable') else 'not '}Pickable", o.id)
        held = self.held
        if held == o.id:
            self.check("state", "held", True, f"{o.id} is already in the hand", o.id)
        else:
            self.check("state", "hand_free", held is None,
                       "the hand is free" if held is None else f"the hand already holds {held}", o.id)
        if o.mass_kg is None:
            self.check("physical", "payload", True, f"{o.id}'s mass is unknown: assumed within the "
                       f"{self.p.payload_kg:.2f} kg payload", o.id, payload_kg=self.p.payload_kg)
        else:
            ok = o.mass_kg <= self.p.payload_kg
            self.check("physical", "payload", ok,
                       f"{o.id} weighs {o.mass_kg:.2f} kg, {'within' if ok else 'above'} the arm's "
                       f"{self.p.payload_kg:.2f} kg payload", o.id, mass_kg=o.mass_kg, payload_kg=self.p.payload_kg)
        on_top = [x.id for x in G.resting_on(self.objects, o)]
        self.check("state", "clear_on_top", not on_top,
                   f"nothing rests on {o.id}" if not on_top else f"{', '.join(on_top)} rest(s) on {o.id}", o.id)

    def _pick(self, o: TwinObject) -> None:
        self._pick_checks(o)
        self.gate()
        if self.held == o.id:
            return
        c = self._container_access(o)
        # picking out of a container: its box is left out (its walls are a documented gap of the pick)
        exclude = (c.id,) if c is not None and self.is_a(c, "Openable") else ()
        self._reach("grasp", o, G.grasp_target(o), exclude)
        self.do(Step("pick", o.id, {"from": self._where(o)}))

    def _where(self, o: TwinObject) -> str | None:
        c = G.container_of(self.onto, self.objects, o)
        if c is not None:
            return c.id
        s = G.support_of(self.objects, o)
        return s.id if s is not None else None

    def _spot(self, o: TwinObject, r: TwinObject) -> G.Spot:
        robot = self.o(self.robot_id) if self.robot_id else None
        spot, why, data = G.find_spot(self.onto, self.objects, o, r,
                                      prefer=(robot.pose.x, robot.pose.y) if robot else None)
        name = "fits" if spot is not None or "does not fit" in why else "free_space"
        if spot is None:
            self.require("physical" if name == "fits" else "state", name, False, why, r.id, **data)
        self.check("physical", "fits", True, why, r.id, **data)
        return spot  # type: ignore[return-value]

    def _place_into(self, o: TwinObject, r: TwinObject) -> None:
        """Open r if needed, pick o, put it in/on r (r stays open; callers close it)."""
        self.check("functional", "receptacle", self.is_a(r, "Receptacle"),
                   f"{r.id} is a {r.cls}, which is {'' if self.is_a(r, 'Receptacle') else 'not '}a Receptacle", r.id)
        self.check("functional", "distinct", r.id != o.id, f"{o.id} cannot go into itself" if r.id == o.id
                   else f"{o.id} and {r.id} are different objects", o.id)
        self._pick_checks(o)
        self.gate()
        spot = self._spot(o, r)
        if self.is_a(r, "Openable") and r.state.get("isOpen") is False:
            if self.held is not None:
                self.require("state", "hand_free", False, f"{r.id} is closed and the hand holds {self.held}: "
                             "one arm cannot open it", r.id)
            self._open(r, f"{o.id} goes inside: open it before picking {o.id} (one arm)")
        self._pick(self.o(o.id))
        inner = G.interior(self.onto, r)
        walled = inner.placement == "inside" and inner.max_height is not None
        exclude = (r.id,) if inner.placement == "inside" and not walled else ()
        target = G.grasp_target(o, (spot.x, spot.y, spot.z, spot.yaw))
        self._reach("place", self.o(o.id), target, exclude, (self.o(r.id),) if walled else ())
        self.do(Step("place", o.id, {"receptacle": r.id, "relation": inner.placement, "x": round(spot.x, 4),
                                     "y": round(spot.y, 4), "z": round(spot.z, 4), "yaw": round(spot.yaw, 4)}))

    def _put_back(self, o: TwinObject, start: TwinObject) -> None:
        """Return a tool or source to where it was."""
        support = self._where(start) or "floor"
        target = G.grasp_target(o, (start.pose.x, start.pose.y, start.pose.z, start.pose.yaw))
        self._reach("place", o, target)
        self.do(Step("place", o.id, {"receptacle": support, "relation": "onTopOf", "x": start.pose.x,
                                     "y": start.pose.y, "z": start.pose.z, "yaw": start.pose.yaw}))

    def _choose(self, role: str, given: str | None, candidates: list[TwinObject], o: TwinObject,
                judge: Callable[[TwinObject], tuple[bool, str]], what: str,
                order: Callable[[TwinObject], Any] | None = None) -> TwinObject:
        """The object for a role: the given one if it qualifies, else the nearest qualifying one."""
        if given is not None:
            a = self.o(given)
            ok, why = judge(a)
            self.require("functional", role, ok, why, a.id)
            self.chosen[role] = Chosen(a.id, f"requested; {why}")
            return a
        verdicts = [(a, *judge(a)) for a in candidates]
        good = [(a, why) for a, ok, why in verdicts if ok]
        if not good:
            detail = "; ".join(f"{a.id}: {why}" for a, _, why in verdicts) or f"there is no {what} in the home"
            self.require("functional", role, False, f"no {what} for {o.id}: {detail}", o.id)
        if order is None:
            good.sort(key=lambda t: (self._occupied(t[0], o), self._dist(t[0], o), t[0].id))
            best = "nearest free one"
        else:
            good.sort(key=lambda t: order(t[0]))
            best = "first by preference"
        a, why = good[0]
        others = [x.id for x, _ in good[1:]]
        because = "the only one" if not others else f"{best} of {', '.join([a.id, *others])}"
        self.check("functional", role, True, why, a.id)
        self.chosen[role] = Chosen(a.id, f"{why} ({because})")
        return a

    def _occupied(self, a: TwinObject, o: TwinObject) -> bool:
        if not self.is_a(a, "Receptacle"):
            return False
        spot, _, _ = G.find_spot(self.onto, self.objects, o, a)
        return spot is None

