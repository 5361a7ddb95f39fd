"""Obstacle sources: EnvFacets, FixedFacets, the protocol and the checks the shield applies to a source."""

import numpy as np
import pytest
from shield_stub_env import StubRoomEnv, make_stub

from aca_gym.geometry import facet_normals
from aca_gym.room import RoomConfig
from aca_gym.shields.obstacles import EnvFacets, FixedFacets, ObstacleSource, check_source, read_source


def _tilted_triangles(rng: np.random.Generator, n: int = 6) -> np.ndarray:
    return rng.uniform(-2.0, 2.0, (n, 3, 3))


def test_fixed_facets_move_each_triangle_along_its_normal():
    tri = _tilted_triangles(np.random.default_rng(1))
    source = FixedFacets(tri)
    grown = source.facets(0.25)
    normals = facet_normals(tri)
    # every vertex moved by 0.25 m along its own facet's normal; the shape of each triangle is unchanged
    np.testing.assert_allclose(grown - tri, 0.25 * np.repeat(normals[:, None, :], 3, axis=1), atol=1e-12)
    np.testing.assert_allclose(facet_normals(grown), normals, atol=1e-12)
    assert np.array_equal(source.facets(0.0), tri) and len(source) == 6


def test_fixed_facets_copy_their_input_and_are_read_only():
    tri = _tilted_triangles(np.random.default_rng(2))
    source = FixedFacets(tri)
    tri[:] = 0.0
    assert np.all(source.facets(0.0) != 0.0)
    with pytest.raises(ValueError, match="read-only"):
        source.facets(0.0)[0, 0, 0] = 1.0


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((2, 3)), r"\(F, 3, 3\)"),
        (np.zeros((2, 3, 2)), r"\(F, 3, 3\)"),
        (np.full((1, 3, 3), np.nan), "finite"),
        (np.zeros((1, 3, 3)), "zero area"),
    ],
)
def test_fixed_facets_reject_what_is_not_a_triangle_set(bad, match):
    with pytest.raises(ValueError, match=match):
        FixedFacets(bad)


def test_env_facets_read_the_env_anew_on_each_call():
    env = make_stub()  # wrapped: EnvFacets reads env.unwrapped
    source = EnvFacets(env)
    assert source.base is env.unwrapped
    np.testing.assert_array_equal(source.facets(0.3), env.unwrapped.room.facets(0.3))
    env.unwrapped.room = RoomConfig.coerce(
        {"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 1], "half_extents": [0.5, 0.5, 0.5]}]}
    )
    assert source.facets(0.0).shape == (24, 3, 3)
    with pytest.raises(TypeError, match="obstacle_facets"):
        EnvFacets(object())


def test_what_counts_as_a_source():
    room = RoomConfig.coerce({"size": [6, 5, 3]})
    for source in (room, FixedFacets(room.facets(0.0)), EnvFacets(StubRoomEnv())):
        assert isinstance(source, ObstacleSource) and check_source(source) is source
    for bad in (None, 3.0, room.facets(0.0)):
        assert not isinstance(bad, ObstacleSource)
        with pytest.raises(TypeError, match="obstacles must be an obstacle source"):
            check_source(bad)


def test_read_source_checks_shape_count_and_finiteness():
    room = RoomConfig.coerce({"size": [6, 5, 3]})
    out = read_source(room, 0.3, count=12)
    assert out.dtype == np.float64 and out.shape == (12, 3, 3)
    with pytest.raises(ValueError, match="obstacles.facets.*12 facets, but 13"):
        read_source(room, 0.3, count=13)
