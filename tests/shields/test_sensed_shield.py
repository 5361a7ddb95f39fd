"""The shield with perception="sensed": seeded approaches stay collision-free on its own voxel map, unknown space
is an obstacle, the env's geometry is never read, errors name the missing sensor, episodes are deterministic."""

import gymnasium
import numpy as np
import pytest

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.shields import ACAShield
from aca_gym.shields.config import ShieldConfig
from aca_gym.shields.perception import FREE, UNKNOWN, SensedMap

EMPTY_ROOM = {"size": [6.0, 5.0, 3.0], "obstacles": []}
PILLAR_ROOM = {"size": [6.0, 5.0, 3.0], "obstacles": [{"center": [4.5, 2.5, 1.5], "half_extents": [0.3, 0.3, 1.5]}]}
GOAL = [0.5, 0.5, 2.5]


def _env(room=EMPTY_ROOM, sensor="lidar", seconds=6.0, perception="sensed", **kwargs):
    env = gymnasium.make(
        "ACARoom-v0", scenario="default", room=room, sensor=sensor, max_episode_steps=int(seconds / 0.02)
    )
    return ACAShield(env, perception=perception, **kwargs)


def _fly(env, action, start, seed=0):
    """Fly a constant normalised action from ``start``: per-step shield records, collided, least clearance,
    the positions flown."""
    env.reset(seed=seed, options={"position": start, "velocity": [0, 0, 0], "goal": GOAL})
    records, collided, least, positions = [], False, np.inf, []
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        done = terminated or truncated
        collided |= bool(info["collision"])
        least = min(least, float(info["clearance"]))
        records.append(info["shield"])
        positions.append(info["true_state"][:3].copy())
    return records, collided, least, np.array(positions)


# ------------------------------------------------------------------------------------------ approaches
@pytest.mark.parametrize(
    ("action", "start"),
    [
        ([0, 0, 1], [1.0, 2.5, 1.5]),  # head-on, full pitch toward the x = 6 m wall
        ([0, 0.5, 1], [1.5, 3.5, 1.2]),  # oblique: +x and -y (roll toward -y), onto the x = 6 m wall
        ([0, -1, 1], [3.0, 2.0, 1.5]),  # into the (6, 5) corner at full tilt on both axes
    ],
    ids=["head-on", "oblique", "corner"],
)
def test_lidar_approaches_are_collision_free(action, start):
    records, collided, least, _ = _fly(_env(), action, start)
    assert not collided and least > 0.0
    assert any(r["intervened"] for r in records)
    assert records[-1]["map_frames"] >= 50  # 10 Hz over 6 s (and the reset's frame)


def test_lidar_pillar_approach_is_collision_free():
    records, collided, least, _ = _fly(_env(PILLAR_ROOM), [0, 0, 1], [1.0, 2.5, 1.5])
    assert not collided and least > 0.0
    assert any(r["intervened"] for r in records)


def test_depth_camera_head_on_approach_is_collision_free():
    records, collided, least, _ = _fly(_env(sensor="depth"), [0, 0, 1], [1.0, 2.5, 1.5])
    assert not collided and least > 0.0
    assert any(r["intervened"] for r in records)


def test_unshielded_head_on_approach_collides():
    env = gymnasium.make("ACARoom-v0", scenario="default", room=EMPTY_ROOM, max_episode_steps=300)
    env.reset(seed=0, options={"position": [1.0, 2.5, 1.5], "velocity": [0, 0, 0], "goal": GOAL})
    collided = False
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(np.array([0, 0, 1], dtype=np.float32))
        collided |= bool(info["collision"])
        if terminated or truncated:
            break
    assert collided


# ------------------------------------------------------------------------------------------ unknown space
def test_the_shadow_behind_a_pillar_is_unknown_and_part_of_o():
    env = _env(PILLAR_ROOM, sensor={"kind": "lidar", "beams": 256, "rows": 9})  # a row at 0 rad, 1.4 deg apart
    env.reset(seed=0, options={"position": [1.0, 2.5, 1.5], "velocity": [0, 0, 0], "goal": GOAL})
    vm = env.sensed_map.map
    shadow, beside = [5.4, 2.5, 1.5], [5.4, 0.9, 1.5]  # behind the pillar as seen from the start; in the open
    known = vm.known_free()
    assert vm.label_at(shadow) == UNKNOWN and not known[vm.index(shadow)] and vm.distance(shadow) <= 0.0
    assert vm.label_at(beside) == FREE and known[vm.index(beside)]


def test_the_shield_never_enters_space_it_has_not_observed():
    """A lidar that sees only the horizontal plane (one row at 0 rad): a full climb is stopped within the
    known-free start bubble, where the oracle lets it climb toward the ceiling."""
    plane = {"kind": "lidar", "rows": 1, "elevation": [0.0, 0.0], "beams": 64}
    start = [3.0, 2.5, 1.2]
    sensed, collided, _, flown = _fly(_env(sensor=plane, seconds=3.0), [1, 0, 0], start)
    oracle, _, _, oracle_flown = _fly(_env(sensor=plane, seconds=3.0, perception="oracle"), [1, 0, 0], start)
    assert not collided
    assert any(r["intervened"] for r in sensed)
    bubble = 0.35 + 0.1  # r + margin + 0.1 m (the wrapper's start bubble)
    assert flown[:, 2].max() < start[2] + bubble
    assert oracle_flown[:, 2].max() > start[2] + 0.8


# ------------------------------------------------------------------------------------------ the env's geometry
def test_sensed_mode_never_calls_obstacle_facets():
    env = _env()

    def refuse(inflate=0.0):
        raise AssertionError("obstacle_facets called in sensed mode")

    env.unwrapped.obstacle_facets = refuse
    records, collided, _, _ = _fly(env, [0, 0, 1], [1.0, 2.5, 1.5])
    assert not collided and any(r["intervened"] for r in records)
    oracle = ACAShield(env.env)  # the same env with the oracle reads the facets on reset
    with pytest.raises(AssertionError, match="obstacle_facets called"):
        oracle.reset(seed=0)


def test_missing_sensor_reading_is_a_clear_value_error():
    env = _env(sensor=None)
    with pytest.raises(ValueError, match=r"perception='sensed' needs info\['sensor'\].*sensor='lidar'"):
        env.reset(seed=0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"perception": "lidar"}, "perception"),
        ({"sensitivities": "backward"}, "sensitivities"),
        ({"config": "cp"}, "perception='sensed' works with method"),
        ({"config": "cbf"}, "perception='sensed' works with method"),
    ],
)
def test_bad_perception_settings_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        _env(**kwargs)


def test_obstacles_and_sensed_perception_conflict():
    from aca_gym.shields.obstacles import FixedFacets

    with pytest.raises(ValueError, match="obstacles"):
        _env(obstacles=FixedFacets(np.zeros((0, 3, 3))))


def test_config_keys_and_pass_through():
    assert ShieldConfig.load(None).perception == "oracle"
    assert ShieldConfig.load(None).sensitivities == "forward"
    env = _env(sensitivities="central", config={"perception": "oracle"}, perception="sensed")
    assert env.filter.sensitivities == "central" and env.config.perception == "sensed"
    env.reset(seed=0)
    assert env.filter.sensitivities == "central"


def test_stop_baseline_runs_on_the_sensed_map():
    records, collided, least, _ = _fly(_env(config="stop"), [0, 0, 1], [1.0, 2.5, 1.5])
    assert not collided and least > 0.0 and any(r["intervened"] for r in records)


# ------------------------------------------------------------------------------------------ determinism
def test_sensed_episodes_are_deterministic():
    def run():
        env = gymnasium.make("ACARoom-v0", scenario="cluttered", sensor="lidar", max_episode_steps=200)
        shield = ACAShield(env, perception="sensed")
        shield.reset(seed=3)
        out = []
        for t in range(200):
            s = shield.unwrapped.state
            g = shield.unwrapped.goal - s[:3]
            action = np.clip([g[2], -2 * g[1], 2 * g[0] + np.sin(t / 10)], -1, 1).astype(np.float32)
            _, _, terminated, truncated, info = shield.step(action)
            out.append(np.concatenate([info["shield"]["delta_u"], info["true_state"]]))
            if terminated or truncated:
                break
        return np.array(out), shield.sensed_map.map.logodds.copy()

    (a, la), (b, lb) = run(), run()
    assert np.array_equal(a, b) and np.array_equal(la, lb)
    assert np.abs(a[:, :3]).sum() > 0.0  # the shield did act


@pytest.mark.parametrize("seed", [10, 14])
def test_a_thin_slab_between_observed_free_voxels_stays_in_o(seed, monkeypatch):
    """``stress_low_ceiling`` draws a 2 cm slab, seen edge-on by the lidar.  With plain log-odds, rays passing
    beside it freed the voxels a return had marked, the map's fill (0.15 m) closed the free space over it, and
    the reckless-obstacle pilot was flown into it.  Sticky hits (the default) keep it in O with the fill too,
    and the default map_fill 0 (a voxel no ray crossed stays O) flies the same seeds clear."""
    import functools

    import aca_gym.shields.wrapper as wrapper
    from aca_gym.agents.battery import fly_operator
    from aca_gym.shields.config import load_shield_config

    def fly(fill: float, sticky: bool):
        monkeypatch.setattr(wrapper, "SensedMap", functools.partial(SensedMap, sticky_hits=sticky))
        config = load_shield_config("default").replace(perception="sensed", map_fill=fill)
        env = ACAShield(
            gymnasium.make("ACARoom-v0", scenario="stress_low_ceiling", sensor="lidar", max_episode_steps=10**6),
            config=config,
        )
        try:
            return fly_operator(env, "reckless-obstacle", seed, 20.0)
        finally:
            env.close()

    assert fly(0.15, sticky=False).collision
    for fill in (0.15, 0.0):
        outcome = fly(fill, sticky=True)
        assert not outcome.collision and outcome.min_clearance > 0.0, fill
    assert ShieldConfig().map_fill == 0.0 and load_shield_config("default").map_fill == 0.0
