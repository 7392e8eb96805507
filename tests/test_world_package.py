"""The world package's seams: derivation without a store, partial writes, filters validated, open states consistent."""

from __future__ import annotations

import pytest

from semantic_twin.codec import Room, Rooms
from semantic_twin.errors import InvalidQueryError, InvalidStateError
from semantic_twin.objects import Pose, Size
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore, RemoteStore, Store
from semantic_twin.world import World
from semantic_twin.world.derivation import derive_all, derive_changes
from semantic_twin.world.image import HomeState

HOME = "paper_lab"


def _obj(onto: Ontology, oid: str, cls: str, x: float, z: float, size: tuple[float, float, float]):
    from semantic_twin.codec import spec_to_object

    spec = dict(id=oid, cls=cls, pose=Pose(x, 0.0, z), size=Size(*size))
    return spec_to_object(spec, onto, Rooms({"r": Room("r", "Kitchen", None, (-5, -5, 5, 5))}))


def test_derivation_runs_on_an_image_without_a_store(ontology: Ontology) -> None:
    table = _obj(ontology, "table", "Table", 0.0, 0.0, (1.0, 1.0, 0.75))
    cup = _obj(ontology, "cup", "Cup", 0.0, 0.75, (0.08, 0.08, 0.1))
    microwave = _obj(ontology, "mw", "Microwave", 3.0, 0.0, (0.5, 0.4, 0.3))
    state = HomeState("h", None, "rev")
    derive_all(ontology, state, {o.id: o for o in (table, cup, microwave)})
    assert state.objects["cup"].relations.on_top_of == "table"
    assert state.objects["cup"].heated_by == ("mw",)
    # Moving the cup off the table: the change names the cup, and the table's view of it is unchanged.
    moved = cup.with_(pose=Pose(2.0, 0.0, 0.0))
    changes, _ = derive_changes(ontology, state, {"cup": moved})
    assert changes["cup"].relations.on_top_of is None
    assert state.objects["cup"].relations.on_top_of == "table"  # the image itself is not written


def test_the_stores_satisfy_the_protocol() -> None:
    members = [m for m in ("write_lock", "generation", "snapshot_dir", "query", "update", "values", "triples",
                           "load", "commit", "time_limit", "close") if hasattr(Store, m)]
    assert len(members) == 11
    for store in (EmbeddedStore(None), RemoteStore("http://127.0.0.1:9")):
        assert all(hasattr(store, m) for m in members), type(store).__name__
    assert EmbeddedStore(None).generation == 0 and RemoteStore("http://127.0.0.1:9").generation is None


def test_a_partial_pose_keeps_the_other_coordinates(lab: World) -> None:
    before = lab.get(HOME, "cup").pose
    moved = lab.update(HOME, "cup", pose={"x": before.x + 0.05, "y": before.y})
    assert (moved.pose.z, moved.pose.yaw) == (before.z, before.yaw)
    assert moved.relations.on_top_of == "table2"  # still on the table, not on the floor
    assert lab.update(HOME, "cup", size={"z": 0.2}).size.x == lab.get(HOME, "cup").size.x


def test_is_open_and_openness_agree(lab: World) -> None:
    opened = lab.update(HOME, "fridge", state={"isOpen": True})
    assert opened.state["isOpen"] is True and opened.state["openness"] == 1.0
    half = lab.update(HOME, "fridge", state={"openness": 0.5})
    assert half.state["isOpen"] is True
    closed = lab.update(HOME, "fridge", state={"isOpen": False})
    assert closed.state["openness"] == 0.0
    with pytest.raises(InvalidStateError, match="contradicts"):
        lab.update(HOME, "fridge", state={"isOpen": True, "openness": 0.0})
    assert lab.get(HOME, "fridge").state == closed.state


@pytest.mark.parametrize("state", [{"isOpen": "no"}, {"openness": 2.0}, {"nope": True}])
def test_python_state_filters_are_validated(lab: World, state: dict) -> None:
    with pytest.raises(InvalidStateError):
        lab.objects(HOME, state=state)


def test_python_page_filters_are_validated(lab: World) -> None:
    with pytest.raises(InvalidQueryError):
        lab.objects(HOME, limit=-1)
    with pytest.raises(InvalidQueryError):
        lab.objects(HOME, offset=-2)


def test_a_bowl_of_exactly_the_cavity_fits_and_a_larger_one_is_told_why(world: World) -> None:
    world.create_home("k")
    world.add("k", id="mw", cls="Microwave", pose={"x": 0, "y": 0}, size={"x": 0.5, "y": 0.4, "z": 0.3})
    exact = {"x": 0.28, "y": 0.35, "z": 0.21}  # 0.7 x the microwave, which the float products miss by an ulp
    world.add("k", id="bowl", cls="Bowl", pose={"x": 3, "y": 0}, size=exact, material="Ceramic")
    assert world.why_not_heat("k", "bowl", "mw")[0]
    world.update("k", "bowl", size={"x": 0.281})
    ok, reason = world.why_not_heat("k", "bowl", "mw")
    assert not ok and "0.281" in reason and "0.280 x 0.350 x 0.210 m cavity" in reason


def test_a_burner_takes_an_overhanging_pot_but_not_a_huge_one(world: World) -> None:
    world.create_home("k")
    world.add("k", id="burner", cls="StoveBurner", pose={"x": 0, "y": 0}, size={"x": 0.2, "y": 0.2, "z": 0.05})
    world.add("k", id="pot", cls="Pot", pose={"x": 3, "y": 0}, size={"x": 0.5, "y": 0.5, "z": 0.3}, material="Metal")
    assert world.why_not_heat("k", "pot", "burner")[0]
    world.update("k", "pot", size={"x": 0.6, "y": 0.6})
    ok, reason = world.why_not_heat("k", "pot", "burner")
    assert not ok and "0.600 m is over 2.5 x burner's wider side 0.200 m" in reason
