"""The spawn check decides whether a start or goal region holds a clear point (envs/spawn.py)."""

import numpy as np
import pytest
import yaml

from aca_gym.envs.collision import RoomGeometry
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.envs.spawn import clearest_point
from aca_gym.room import RoomConfig

_L_ROOM = {"size": [10, 10, 3], "obstacles": [{"center": [6, 6, 1.5], "half_extents": [4, 4, 1.5]}]}


def _write(tmp_path, room, **changes):
    data = {"description": "spawn test", "room": room, "vehicle": "ardrone2", **changes}
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_an_l_shaped_corridor_2_m_wide_is_accepted_and_starts_lie_in_it(tmp_path):
    env = ACARoomEnv(_write(tmp_path, _L_ROOM))
    try:
        for seed in range(5):
            env.reset(seed=seed)
            for point in (env.state[:3], env.goal):
                assert point[0] < 2.0 or point[1] < 2.0  # the block fills x >= 2 and y >= 2
                assert env.room.clearance(point, env.robot_radius) > env.scenario.spawn_margin
    finally:
        env.close()


def test_a_corridor_narrower_than_two_clearances_is_refused(tmp_path):
    # The free strip x in [0, 0.7] m is narrower than 2 (r + spawn_margin) for the ardrone2: no point fits.
    room = {"size": [10, 10, 3], "obstacles": [{"center": [5.35, 5, 1.5], "half_extents": [4.65, 5, 1.5]}]}
    message = r"start_region .* r \+ spawn_margin = 0.4 m \(no point of it is more than 0\.(3\d\d|400) m from"
    with pytest.raises(ValueError, match=message):
        ACARoomEnv(_write(tmp_path, room))


def test_the_check_agrees_with_a_dense_sample_and_returns_a_clear_witness():
    room = RoomConfig.coerce(
        {
            "size": [6, 5, 3],
            "obstacles": [
                {"center": [3, 2.5, 1.0], "half_extents": [1.2, 0.6, 1.0], "yaw": 0.4},
                {"center": [1.5, 1.0, 1.5], "half_extents": [0.5, 0.5, 1.5]},
            ],
        }
    )
    geometry = RoomGeometry(room)
    rng = np.random.default_rng(1)
    outcomes = set()
    for _ in range(40):
        low = rng.uniform([0.2, 0.2, 0.2], [5.0, 4.0, 2.0])
        high = low + rng.uniform(0.05, 1.5, 3)
        high = np.minimum(high, [5.8, 4.8, 2.8])
        clearance = float(rng.uniform(0.1, 0.6))
        witness, bound = clearest_point(low, high, geometry, clearance)
        outcomes.add(witness is None)
        sample = rng.uniform(low, high, size=(4000, 3))
        best = max(geometry.signed_distance(*p) for p in sample)
        if witness is None:
            assert best <= bound + 1e-12 and bound <= clearance + 1e-3
        else:
            assert np.all(witness >= low) and np.all(witness <= high)
            assert geometry.signed_distance(*witness) == bound > clearance
    assert outcomes == {True, False}  # both answers were exercised


def test_an_exact_tie_is_refused_quickly_with_a_proved_bound():
    # A corridor exactly 2 c wide: the best point is exactly c from both sides, which is not more than c.
    c = 0.25
    room = RoomConfig.coerce(
        {"size": [4, 4, 3], "obstacles": [{"center": [2.25, 2, 1.5], "half_extents": [1.75, 2, 1.5]}]}
    )
    witness, bound = clearest_point(np.array([c, c, c]), np.array([4 - c, 4 - c, 3 - c]), RoomGeometry(room), c)
    assert witness is None and c <= bound <= c + 0.05


def test_a_room_whose_only_candidates_are_ties_is_refused_saying_what_was_proved(tmp_path):
    # The strip x in [0, 0.8] m is exactly 2 (r + spawn_margin) wide for the ardrone2: its middle is exactly
    # 0.4 m from both sides, not more.  The search runs out of cells before its bound falls to 0.401 m, and
    # the message says so ("showed no point") with the bound it proved.
    room = {"size": [10, 10, 3], "obstacles": [{"center": [5.4, 5, 1.5], "half_extents": [4.6, 5, 1.5]}]}
    message = r"start_region .* showed no point clear .* 0.4 m \(no point of it is more than 0\.4[01]\d m from"
    with pytest.raises(ValueError, match=message):
        ACARoomEnv(_write(tmp_path, room))


@pytest.mark.parametrize("change, message", [({"tolerance": 0.0}, "tolerance"), ({"max_cells": 0}, "max_cells")])
def test_bad_search_settings_name_the_field(change, message):
    geometry = RoomGeometry(RoomConfig.coerce({"size": [4, 4, 3], "obstacles": []}))
    with pytest.raises(ValueError, match=message):
        clearest_point(np.zeros(3), np.ones(3), geometry, 0.1, **change)
