"""`World.at(home, t)`: one home as the twin held it at time t, read-only, with every query method of `World`."""

from __future__ import annotations

import threading
from typing import Any

from .errors import TwinError, UnknownHomeError
from .history import History, ObjectsAt
from .world.image import HomeState
from .live import check_robot, initial_state
from .robot_state import RobotState
from .world import World


class HistoricState(HomeState):
    """A home image whose objects are those recorded at one time (`history.ObjectsAt`)."""

    def ids_of_type(self, cls: str) -> set[str]:
        return self.objects.ids_of_type(cls)  # type: ignore[attr-defined]


class ReadOnlyError(TwinError):
    """A write to a view of the past."""


class WorldAt(World):
    """The World's query methods answered from a home's recorded objects at one time (no writes, no SPARQL)."""

    def __init__(self, world: World, st: HomeState, objects: ObjectsAt, t: float,
                 history: History, kit: Any) -> None:
        # No World.__init__: this view owns no store; it answers from the objects recorded at time t.
        self.ontology = world.ontology
        self.store = world.store
        self.time = t
        self._history = history
        self._kit = kit
        self._lock = threading.RLock()
        self._listeners = []
        self._live = {}
        self._state = HistoricState(st.id, st.label, f"at {t}", st.rooms, objects, {})  # type: ignore[arg-type]

    def _home(self, home: str) -> HomeState:
        if home != self._state.id:
            raise UnknownHomeError(f"this view holds home {self._state.id!r} at {self.time}, not {home!r}")
        return self._state

    def _apply(self, *args: Any, **kwargs: Any) -> Any:
        raise ReadOnlyError(f"a view of home {self._state.id!r} at {self.time} is read-only")

    def set_robot_state(self, home: str, robot: str, message: Any) -> RobotState:
        return self._apply()

    def query(self, *args: Any, **kwargs: Any) -> Any:
        raise ReadOnlyError("SPARQL answers the present store; a view of the past answers the planning queries only")

    def robot_state(self, home: str, robot: str, *, at: float | None = None) -> RobotState:
        """The robot's recorded state at the view's time (its object's pose and default joints if none)."""
        st = self._home(home)
        obj = check_robot(self.ontology, st.objects, home, robot)
        return self._history.robot_at(robot, self.time) or initial_state(obj, self._kit.table)

    def close(self) -> None:
        """Nothing to close: the view shares the world's store."""
