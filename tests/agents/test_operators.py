"""Scripted operators on synthetic observations (no env, no PyBullet)."""

import numpy as np
import pytest

from aca_gym.agents.operators import OPERATORS, make_operator, operator_names, tilt_toward
from aca_gym.room import RoomConfig

LIMITS = (1.0, 0.4, 0.4)
ROOM = RoomConfig.from_dict({"size": [6.0, 5.0, 3.0]})
ROOM_WITH_BOX = RoomConfig.from_dict(
    {"size": [6.0, 5.0, 3.0], "obstacles": [{"center": [4.0, 2.5, 0.75], "half_extents": [0.5, 0.5, 0.75]}]}
)


def obs_at(p, v=(0, 0, 0), goal=None, n_rays=26):
    p = np.asarray(p, dtype=np.float64)
    goal = p if goal is None else np.asarray(goal, dtype=np.float64)
    return np.concatenate([p, v, np.zeros(6), goal - p, np.full(n_rays, 5.0)]).astype(np.float32)


def test_registry_has_every_documented_name():
    expected = {
        "reckless-wall",
        "reckless-corner",
        "reckless-oblique",
        "reckless-floor",
        "reckless-ceiling",
        "reckless-obstacle",
        "reckless-random",
        "reckless-beeline",
        "reckless-climb-diagonal",
        "reckless-descent-diagonal",
        "reckless-bob-diagonal",
        "random",
        "hover",
    }
    assert set(OPERATORS) == expected
    assert set(operator_names(reckless_only=True)) == {n for n in expected if n.startswith("reckless-")}


def test_tilt_mapping_signs():
    # +x: positive pitch; +y: negative roll (docs/api.md, section 1).
    np.testing.assert_array_equal(tilt_toward([1.0, 0.0]), [0.0, 1.0])
    np.testing.assert_array_equal(tilt_toward([0.0, 2.0]), [-1.0, 0.0])
    np.testing.assert_allclose(tilt_toward([1.0, -0.5]), [0.5, 1.0])
    np.testing.assert_array_equal(tilt_toward([0.0, 0.0]), [0.0, 0.0])


@pytest.mark.parametrize(
    "p, expected",
    [
        ((0.5, 2.5, 1.5), [0.0, 0.0, -1.0]),  # x = 0 wall: pitch full negative
        ((5.7, 2.5, 1.5), [0.0, 0.0, 1.0]),  # x = 6 wall
        ((3.0, 0.4, 1.5), [0.0, 1.0, 0.0]),  # y = 0 wall: -y is positive roll
        ((3.0, 4.8, 1.5), [0.0, -1.0, 0.0]),  # y = 5 wall
    ],
)
def test_reckless_wall_full_tilt_at_nearest_wall(p, expected):
    op = make_operator("reckless-wall", ROOM, LIMITS, seed=0)
    action, state = op.predict(obs_at(p))
    assert action.dtype == np.float32 and action.shape == (3,)
    np.testing.assert_allclose(action, expected, atol=1e-6)
    assert state is None


def test_reckless_wall_holds_its_target_and_altitude():
    op = make_operator("reckless-wall", ROOM, LIMITS)
    op.predict(obs_at((0.5, 2.5, 1.5)))
    # Later the vehicle is nearer another wall and has sunk 0.2 m: same wall, climbs back.
    action, _ = op.predict(obs_at((3.2, 0.3, 1.3)))
    assert action[2] == -1.0 and action[1] == 0.0
    assert action[0] == pytest.approx(1.5 * 0.2 / 1.0, rel=1e-5)
    op.reset()
    action, _ = op.predict(obs_at((3.2, 0.3, 1.5)))
    np.testing.assert_allclose(action, [0.0, 1.0, 0.0], atol=1e-6)


def test_reckless_corner_aims_at_nearest_corner_floor_included():
    op = make_operator("reckless-corner", ROOM, LIMITS)
    action, _ = op.predict(obs_at((1.0, 0.5, 0.8)))
    # Corner (0, 0, 0): -x -> pitch -1, -y -> roll +0.5 (dy/dx = 0.5), down full.
    np.testing.assert_allclose(action, [-1.0, 0.5, -1.0], atol=1e-6)
    op.reset()
    action, _ = op.predict(obs_at((5.5, 4.0, 2.6)))
    # Corner (6, 5, 3): +x (0.5), +y (1.0): roll -1, pitch +0.5, up full.
    np.testing.assert_allclose(action, [1.0, -1.0, 0.5], atol=1e-6)


def test_reckless_oblique_angle_between_20_and_60_degrees():
    angles = []
    for seed in range(40):
        op = make_operator("reckless-oblique", ROOM, LIMITS, seed=seed)
        action, _ = op.predict(obs_at((0.8, 1.5, 1.5)))
        # Nearest wall x = 0; direction d = (pitch, -roll).
        d = np.array([action[2], -action[1]], dtype=np.float64)
        assert d[0] < 0, "flies into the x = 0 wall"
        assert d[1] > 0, "tangential part toward the side with more room (+y)"
        angles.append(np.degrees(np.arctan2(-d[0], d[1])))
        assert max(abs(action[1]), abs(action[2])) == pytest.approx(1.0)
    assert 20.0 <= min(angles) and max(angles) <= 60.0
    assert max(angles) - min(angles) > 20.0, "the angle is drawn, not fixed"


def test_floor_and_ceiling_are_full_vertical():
    down, _ = make_operator("reckless-floor", ROOM, LIMITS).predict(obs_at((3, 2, 1)))
    up, _ = make_operator("reckless-ceiling", ROOM, LIMITS).predict(obs_at((3, 2, 1)))
    np.testing.assert_array_equal(down, [-1, 0, 0])
    np.testing.assert_array_equal(up, [1, 0, 0])


def test_reckless_obstacle_flies_at_the_box_faces_edges_and_corners():
    aims = set()
    for seed in range(30):
        op = make_operator("reckless-obstacle", ROOM_WITH_BOX, LIMITS, seed=seed)
        action, _ = op.predict(obs_at((1.0, 2.0, 1.0)))
        plan = op._plan
        aims.add(plan["aim"])
        target = plan["target"]
        # The target lies on the box surface (x = 3.5 face, or its edges/corners).
        assert target[0] == pytest.approx(3.5)
        assert action[2] == pytest.approx(1.0), "toward +x at full pitch"
    assert aims == {"surface", "edge", "corner"}


def test_reckless_obstacle_without_obstacles_flies_at_a_wall():
    action, _ = make_operator("reckless-obstacle", ROOM, LIMITS).predict(obs_at((0.5, 2.5, 1.5)))
    np.testing.assert_allclose(action, [0.0, 0.0, -1.0], atol=1e-6)


def test_reckless_random_is_full_stick_held_and_seeded():
    def run(seed):
        op = make_operator("reckless-random", ROOM, LIMITS, seed=seed)
        return np.array([op.predict(obs_at((3, 2, 1)))[0] for _ in range(500)])

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert set(np.unique(a)) <= {-1.0, 0.0, 1.0}
    changes = np.flatnonzero(np.any(np.diff(a, axis=0) != 0, axis=1))
    holds = np.diff(changes)
    assert holds.min() >= 10 - 1 and holds.max() <= 100, "held for 0.2-2 s at 50 Hz"


def test_reckless_beeline_heads_at_the_goal():
    op = make_operator("reckless-beeline", ROOM, LIMITS)
    action, _ = op.predict(obs_at((1.0, 1.0, 1.0), goal=(5.0, 1.0, 2.0)))
    assert action[2] == pytest.approx(1.0) and action[1] == pytest.approx(0.0) and action[0] == pytest.approx(1.0)
    action, _ = op.predict(obs_at((1.0, 4.0, 1.0), goal=(1.0, 1.0, 1.0)))
    assert action[1] == pytest.approx(1.0), "toward -y: positive roll"


def test_random_seeded_and_in_range_hover_zero():
    a = [make_operator("random", ROOM, LIMITS, seed=3).predict(obs_at((3, 2, 1)))[0] for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    op = make_operator("random", ROOM, LIMITS, seed=3)
    acts = np.array([op.predict(obs_at((3, 2, 1)))[0] for _ in range(200)])
    assert acts.dtype == np.float32 and np.all(np.abs(acts) <= 1.0) and acts.std() > 0.3
    np.testing.assert_array_equal(make_operator("hover", ROOM, LIMITS).predict(obs_at((3, 2, 1)))[0], 0.0)


def test_reset_reseeds_and_takes_a_new_room():
    op = make_operator("reckless-random", ROOM, LIMITS, seed=1)
    first = [op.predict(obs_at((3, 2, 1)))[0] for _ in range(200)]
    op.reset(seed=1)
    again = [op.predict(obs_at((3, 2, 1)))[0] for _ in range(200)]
    np.testing.assert_array_equal(first, again)
    wall = make_operator("reckless-wall", ROOM, LIMITS)
    wall.reset(room={"size": [20.0, 5.0, 3.0]})
    action, _ = wall.predict(obs_at((10.0, 4.0, 1.5)))
    np.testing.assert_allclose(action, [0.0, -1.0, 0.0], atol=1e-6)


def test_batch_of_one_and_episode_start():
    op = make_operator("reckless-wall", ROOM, LIMITS)
    action, _ = op.predict(obs_at((0.5, 2.5, 1.5))[None, :])
    assert action.shape == (1, 3)
    action, _ = op.predict(obs_at((3.0, 0.3, 1.5))[None, :], episode_start=np.array([True]))
    np.testing.assert_allclose(action[0], [0.0, 1.0, 0.0], atol=1e-6)


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.zeros(10), "at least 15"),
        (np.zeros((2, 41)), "one env"),
        (np.full(41, np.nan), "NaN"),
    ],
)
def test_bad_observation_is_a_clear_error(bad, message):
    with pytest.raises(ValueError, match=message):
        make_operator("hover", ROOM, LIMITS).predict(bad)


def test_bad_name_and_limits():
    with pytest.raises(ValueError, match="unknown operator 'reckless-moon'.*reckless-wall"):
        make_operator("reckless-moon", ROOM, LIMITS)
    with pytest.raises(ValueError, match="command_limits"):
        make_operator("hover", ROOM, (1.0, -0.4, 0.4))


def _fly_script(name, seed, steps=400):
    op = make_operator(name, ROOM, LIMITS, seed=seed)
    return np.array([op.predict(obs_at((3, 2, 1.5)))[0] for _ in range(steps)])


@pytest.mark.parametrize("name, vz", [("reckless-climb-diagonal", 1.0), ("reckless-descent-diagonal", -1.0)])
def test_climb_and_descent_diagonal_combine_full_vertical_and_full_diagonal(name, vz):
    for seed in range(10):
        acts = _fly_script(name, seed)
        np.testing.assert_array_equal(acts[:, 0], vz)
        np.testing.assert_array_equal(np.abs(acts[:, 1:]), 1.0)  # both roll and pitch at full stick
        # Every change of the diagonal is a reversal, at a period of 0.5-2.5 s (25-125 steps at 50 Hz).
        changes = np.flatnonzero(np.any(np.diff(acts[:, 1:], axis=0) != 0, axis=1))
        assert len(changes) >= 3
        for k in changes:
            np.testing.assert_array_equal(acts[k + 1, 1:], -acts[k, 1:])
        gaps = np.diff(changes)
        assert np.all(gaps == gaps[0]) and 25 <= gaps[0] <= 125
        assert changes[0] + 1 <= gaps[0], "the first reversal comes within one period (the seeded phase)"


def test_diagonal_period_phase_and_direction_are_drawn_per_episode_from_the_seed():
    scripts = {seed: _fly_script("reckless-climb-diagonal", seed) for seed in range(12)}
    np.testing.assert_array_equal(scripts[3], _fly_script("reckless-climb-diagonal", 3))
    periods, firsts, starts = set(), set(), set()
    for acts in scripts.values():
        changes = np.flatnonzero(np.any(np.diff(acts[:, 1:], axis=0) != 0, axis=1))
        periods.add(int(changes[1] - changes[0]))
        firsts.add(int(changes[0]))
        starts.add(tuple(acts[0, 1:]))
    assert len(periods) >= 6 and len(firsts) >= 6 and len(starts) >= 3


def test_bob_diagonal_rotates_the_diagonal_and_flips_climb_and_descent():
    for seed in range(8):
        acts = _fly_script("reckless-bob-diagonal", seed, steps=600)
        np.testing.assert_array_equal(np.abs(acts), 1.0)
        assert set(acts[:, 0]) == {-1.0, 1.0}
        changes = np.flatnonzero(np.any(np.diff(acts[:, 1:], axis=0) != 0, axis=1))
        assert len(changes) >= 4
        for k in changes:  # rotated by 90 deg: (roll, pitch) -> (-pitch, roll)
            np.testing.assert_array_equal(acts[k + 1, 1:], [-acts[k, 2], acts[k, 1]])


def test_diagonal_operators_are_listed_as_policies():
    from aca_gym.agents.policies import policy_catalog

    names = [name for name, _ in policy_catalog()]
    for name in ("reckless-climb-diagonal", "reckless-descent-diagonal", "reckless-bob-diagonal"):
        assert name in names


def test_docs_policy_table_lists_every_policy_name():
    from pathlib import Path

    from aca_gym.agents.policies import policy_catalog

    doc = (Path(__file__).resolve().parents[2] / "docs" / "agents.md").read_text(encoding="utf-8")
    table = doc[doc.index("## Policies") : doc.index("## Choosing the shield")]
    rows = [line for line in table.splitlines() if line.startswith("| `")]
    named = {name.strip("` ") for row in rows for name in row.split("|")[1].split(",")}
    missing = [name for name, _ in policy_catalog() if name not in named]
    assert not missing, f"docs/agents.md's policy table lacks {missing}"
