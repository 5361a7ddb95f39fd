"""The room is a closed box by construction: obstacles beside it, at any distance, never change how it is treated."""

import warnings

import numpy as np
import pytest

from aca_gym.room import ROOM_FACETS, RoomConfig
from aca_gym.shields.collision import FacetSet, obstacle_labels
from aca_gym.shields.obstacles import EnvFacets, FixedFacets, read_enclosure

#: The red team's room (issue 23): a cabinet 2 (r + margin) = 0.7 m from the walls x = 0, y = 0 and the ceiling.
CABINET_ROOM = {"size": [6, 5, 3], "obstacles": [{"center": [1.1, 1.1, 1.15], "half_extents": [0.4, 0.4, 1.15]}]}


def _room_at(gap: float, size=(6.0, 5.0, 3.0), half=(0.4, 0.4)) -> RoomConfig:
    """A cabinet at ``gap`` (m) from the walls x = 0, y = 0 and the ceiling, and a second box touching it."""
    top = size[2] - gap
    first = {"center": [gap + half[0], gap + half[1], top / 2], "half_extents": [half[0], half[1], top / 2]}
    second = {
        "center": [gap + 3 * half[0], gap + half[1], top / 2],
        "half_extents": [half[0], half[1], top / 2],
    }
    return RoomConfig.from_dict({"size": list(size), "obstacles": [first, second]})


@pytest.mark.parametrize("radius", [0.3, 0.08])  # ardrone2, crazyflie
@pytest.mark.parametrize("margin", [0.0, 0.02, 0.05, 0.1])
@pytest.mark.parametrize("gap_in_d", [2.0, 1.0, 0.0])
def test_obstacles_at_the_critical_distances_leave_the_room_an_enclosure(radius, margin, gap_in_d):
    d = radius + margin
    room = _room_at(gap_in_d * d)
    for inflate in (d, 0.0, radius + 0.5 * margin):
        facets = FacetSet(room.facets(inflate), room.facets(0.0), room.enclosure_facets)
        assert facets.enclosure[:ROOM_FACETS].all() and not facets.enclosure[ROOM_FACETS:].any()
        labels = facets.component
        assert np.all(labels[:ROOM_FACETS] == 0) and np.all(labels[ROOM_FACETS:] > 0)  # the room is alone


def test_the_cabinet_room_of_the_red_team_keeps_its_walls():
    room = RoomConfig.from_dict(CABINET_ROOM)
    facets = FacetSet(room.facets(0.35), room.facets(0.0), room.enclosure_facets)
    assert facets.enclosure[:12].all()
    # A start in the floor's and the wall's margin layers at once, going into the wall: seen at t = 0.
    path = np.array([[0.33, 2.5, 0.33], [0.30, 2.5, 0.33]])
    assert facets.first_hit(path, inside_depth=0.35)[2] >= 0


def test_touching_boxes_are_one_solid_but_never_join_the_room():
    room = _room_at(0.0)  # against two walls and the ceiling, the second box against the first
    labels = obstacle_labels(room.facets(0.0), ROOM_FACETS)
    assert set(labels[:12]) == {0}
    assert len(set(labels[12:])) == 1 and labels[12] != 0  # the two boxes share vertices: one solid


def test_a_declared_enclosure_that_is_not_convex_or_out_of_range_is_refused():
    room = RoomConfig.from_dict(CABINET_ROOM)
    facets = room.facets(0.35)
    with pytest.raises(ValueError, match="enclosure_facets = 24.*convex"):
        FacetSet(facets, enclosure_facets=24)  # the room and the cabinet are no convex enclosure
    for bad in (-1, 25, 1.5, True):
        with pytest.raises(ValueError, match="enclosure_facets"):
            FacetSet(facets, enclosure_facets=bad)


def test_sources_declare_their_room():
    room = RoomConfig.from_dict(CABINET_ROOM)
    assert room.enclosure_facets == 12
    with pytest.warns(UserWarning, match="meet at an edge at an angle"):  # the room's and the box's faces
        assert read_enclosure(FixedFacets(room.facets(0.0)), 24) == 0
    wall = room.facets(0.0)[:2]  # one wall's two coplanar triangles: a virtual wall, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FixedFacets(wall)

    class _BadCount:
        enclosure_facets = 30

        def facets(self, inflate):
            return room.facets(inflate)

    with pytest.raises(ValueError, match="enclosure_facets = 30 must be an integer in \\[0, 24\\]"):
        read_enclosure(_BadCount(), 24)

    class _NoRoom:
        def obstacle_facets(self, inflate):
            return room.facets(inflate)

    assert EnvFacets(_NoRoom()).enclosure_facets == 0
