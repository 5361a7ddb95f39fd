"""Package-level behaviour: registration, config loading, shared geometry and metrics."""

import itertools

import gymnasium
import numpy as np
import pytest

import aca_gym
from aca_gym.config import config_file
from aca_gym.geometry import facet_normals
from aca_gym.metrics import binomial_upper_bound
from aca_gym.room import RoomConfig


def test_registered_on_import():
    assert "ACARoom-v0" in gymnasium.registry
    spec = gymnasium.spec("ACARoom-v0")
    assert spec.max_episode_steps == int(round(aca_gym.EPISODE_SECONDS / aca_gym.CONTROL_DT))


def _room():
    return RoomConfig.from_dict(
        {"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 0.5], "half_extents": [0.5, 0.4, 0.5], "yaw": 0.3}]}
    )


def test_facet_normals_point_into_free_space():
    room = _room()
    facets = room.facets(inflate=0.3)
    assert facets.shape == (24, 3, 3)
    normals = facet_normals(facets)
    centroids = facets.mean(axis=1)
    room_centre = np.array([3.0, 2.5, 1.5])
    assert np.all(np.einsum("ij,ij->i", normals[:12], room_centre - centroids[:12]) > 0)
    assert np.all(np.einsum("ij,ij->i", normals[12:], centroids[12:] - np.array([3, 2.5, 0.5])) > 0)


def test_inflation_moves_every_facet_by_radius():
    room = _room()
    plain, grown = room.facets(0.0), room.facets(0.25)
    normals = facet_normals(plain)
    # Each grown facet's plane lies 0.25 m further toward free space than the true surface.
    offset = np.einsum("ij,ij->i", normals, grown[:, 0] - plain[:, 0])
    np.testing.assert_allclose(offset, 0.25, atol=1e-12)


def test_clearance_exact_values():
    room = _room()
    assert room.clearance(np.array([3.0, 2.5, 2.0]), 0.3) == pytest.approx(0.7)  # 1 m below the ceiling
    assert room.clearance(np.array([0.2, 1.0, 1.5]), 0.3) == pytest.approx(-0.1)  # touching the x=0 wall
    # Inside the obstacle: negative.
    assert room.clearance(np.array([3.0, 2.5, 0.5]), 0.3) < -0.3


@pytest.mark.parametrize(
    "room, message",
    [
        ({"size": [6, 5, -3]}, "RoomConfig.size"),
        ({"size": [6, 5]}, "RoomConfig.size"),
        ({"sise": [6, 5, 3]}, "unknown key 'sise'"),
        (
            {"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 2.8], "half_extents": [0.5, 0.5, 0.5]}]},
            "reaches outside the room",
        ),
        ({"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 1], "half_extents": [0.5, -0.5, 0.5]}]}, "half_extents"),
    ],
)
def test_bad_room_names_the_field(room, message):
    with pytest.raises((ValueError, TypeError), match=message):
        RoomConfig.from_dict(room)


def test_unknown_bundled_config_lists_the_available_ones():
    with pytest.raises(ValueError, match="available"):
        config_file("scenarios", "no_such_scenario")


def test_binomial_upper_bound_rule_of_three_and_monotone():
    assert binomial_upper_bound(0, 300) == pytest.approx(1 - 0.05 ** (1 / 300))
    assert binomial_upper_bound(0, 300) < 3 / 300
    bounds = [binomial_upper_bound(k, 100) for k in range(0, 101, 10)]
    assert all(a < b for a, b in itertools.pairwise(bounds))
    assert binomial_upper_bound(5, 100) == pytest.approx(0.1022533776, rel=1e-8)  # scipy beta.ppf(.95, 6, 95)
    with pytest.raises(ValueError, match="successes"):
        binomial_upper_bound(5, 3)


def test_atomic_write_replaces_whole_file_with_normal_permissions(tmp_path):
    import os
    import stat

    from aca_gym.atomic import atomic_path, write_json_atomic

    target = tmp_path / "out.json"
    write_json_atomic(target, {"a": 1})
    assert target.read_text() == '{\n  "a": 1\n}\n'
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~mask
    # A failing writer leaves the old file untouched and no temporary behind.
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("writer died")
    assert target.read_text() == '{\n  "a": 1\n}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_numba_caches_in_a_folder_per_version_of_the_compiled_sources(tmp_path):
    """numba checks only a cached function's own file; the shield inlines other modules' kernels, so a
    stale cache could run old code. Importing aca_gym points numba at <base>/aca_gym-<hash of the sources>,
    also in worker processes that inherit the variable."""
    import os
    import subprocess
    import sys

    code = (
        "import os, aca_gym; from numba.core import config; "
        "from aca_gym.numba_cache import compiled_sources_digest as d; "
        "print(os.environ['NUMBA_CACHE_DIR'], config.CACHE_DIR, d())"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    folder, numba_dir, digest = out.stdout.split()
    assert folder == numba_dir == str(tmp_path / f"aca_gym-{digest}") and len(digest) == 16
    env["NUMBA_CACHE_DIR"] = folder  # a worker inherits the versioned folder: the same, not nested
    again = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert again.stdout.split()[0] == folder
