"""The baseline shields (stop, cp, cbf): selection by config, safety on head-on approaches, the record, determinism."""

import gymnasium
import numpy as np
import pytest

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.shields import ACAFilter, ACAShield
from aca_gym.shields.baselines import CBFFilter, CPFilter, StopFilter, brake_command, filter_class
from aca_gym.shields.baselines.cp import bin_directions, ray_distances
from aca_gym.shields.config import ShieldConfig

EMPTY_ROOM = {"size": [6.0, 5.0, 3.0], "obstacles": []}
PILLAR_ROOM = {"size": [6.0, 5.0, 3.0], "obstacles": [{"center": [4.5, 2.5, 1.5], "half_extents": [0.3, 0.3, 1.5]}]}
BASELINES = ("stop", "cp", "cbf")
CLASSES = {"stop": StopFilter, "cp": CPFilter, "cbf": CBFFilter}


def _env(name, room=EMPTY_ROOM, seconds=8.0):
    env = gymnasium.make("ACARoom-v0", scenario="default", room=room, max_episode_steps=int(seconds / 0.02))
    return env if name is None else ACAShield(env, config=name)


def _fly(env, action, start, seed=0):
    """Fly a constant normalised action from ``start``; the per-step shield records and the final info."""
    env.reset(seed=seed, options={"position": start, "velocity": [0, 0, 0], "goal": [0.5, 0.5, 2.5]})
    records, collided, least = [], False, np.inf
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        done = terminated or truncated
        collided |= bool(info["collision"])
        least = min(least, float(info["clearance"]))
        if "shield" in info:
            records.append(info["shield"])
    return records, collided, least


# ------------------------------------------------------------------------------------------ selection
@pytest.mark.parametrize("name", BASELINES)
def test_config_name_selects_the_baseline_filter(name):
    env = _env(name)
    assert env.config.method == name
    assert type(env.filter) is CLASSES[name]
    assert filter_class(name) is CLASSES[name]
    env.close()


@pytest.mark.parametrize("name", ["default", "paper", None])
def test_aca_configs_keep_the_aca_filter(name):
    env = ACAShield(gymnasium.make("ACARoom-v0", room=EMPTY_ROOM), config=name)
    assert env.config.method == "aca"
    assert type(env.filter) is ACAFilter
    env.close()


def test_default_by_name_and_by_none_fly_the_same_episode():
    a, _, _ = _fly(_env("default"), [0, 0, 1], [1.0, 2.5, 1.5])
    env = ACAShield(gymnasium.make("ACARoom-v0", room=EMPTY_ROOM, max_episode_steps=400))
    b, _, _ = _fly(env, [0, 0, 1], [1.0, 2.5, 1.5])
    assert len(a) == len(b)
    assert all(np.array_equal(x["delta_u"], y["delta_u"]) for x, y in zip(a, b, strict=True))
    assert any(x["intervened"] for x in a)


# ------------------------------------------------------------------------------------------ safety
def test_unshielded_head_on_approach_collides():
    _, collided, _ = _fly(_env(None), [0, 0, 1], [1.0, 2.5, 1.5])
    assert collided


@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("start", [[1.0, 2.5, 1.5], [3.0, 2.5, 1.0]])
def test_head_on_wall_approach_is_collision_free(name, start):
    records, collided, least = _fly(_env(name), [0, 0, 1], start)  # full pitch toward the x = 6 m wall
    assert not collided
    assert least > 0.0
    assert any(r["intervened"] for r in records)


@pytest.mark.parametrize("name", BASELINES)
def test_head_on_pillar_approach_is_collision_free(name):
    _, collided, least = _fly(_env(name, PILLAR_ROOM), [0, 0, 1], [1.0, 2.5, 1.5])
    assert not collided and least > 0.0


@pytest.mark.parametrize("name", BASELINES)
def test_full_descent_onto_the_floor_is_stopped(name):
    _, collided, least = _fly(_env(name), [-1, 0, 0], [3.0, 2.5, 2.0])
    assert not collided and least > 0.0


# ------------------------------------------------------------------------------------------ the record
@pytest.mark.parametrize("name", BASELINES)
def test_record_has_the_aca_keys_and_types(name):
    records, _, _ = _fly(_env(name, seconds=3.0), [0, 0, 1], [3.5, 2.5, 1.5])
    keys = set(records[0])
    for r in records:
        assert set(r) == keys
        assert r["delta_u"].dtype == np.float64 and r["delta_u"].shape == (3,)
        assert isinstance(r["delta_u_norm"], float) and isinstance(r["delta_u_cost"], float)
        assert isinstance(r["intervened"], bool) and isinstance(r["fallback"], bool)
        assert np.asarray(r["action"]).shape == (3,)
        assert isinstance(r["constraints"], int) and isinstance(r["active_constraints"], int)
        assert isinstance(r["time_to_collision"], float)
        assert r["delta_u_norm"] == pytest.approx(float(np.linalg.norm(r["delta_u"])))
        if not r["intervened"]:
            assert np.all(r["delta_u"] == 0.0) and r["delta_u_cost"] == 0.0
    assert {"episode_interventions", "episode_fallbacks", "delta_u", "time_to_collision"} <= keys
    last = records[-1]
    assert last["episode_interventions"] == sum(r["intervened"] for r in records)
    assert any(np.isfinite(r["time_to_collision"]) for r in records)


@pytest.mark.parametrize("name", BASELINES)
def test_episodes_are_deterministic(name):
    a, _, _ = _fly(_env(name, seconds=4.0), [0.3, -0.5, 1.0], [1.0, 2.5, 1.5], seed=3)
    b, _, _ = _fly(_env(name, seconds=4.0), [0.3, -0.5, 1.0], [1.0, 2.5, 1.5], seed=3)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x["delta_u"], y["delta_u"])
        assert np.array_equal(np.asarray(x["action"]), np.asarray(y["action"]))


@pytest.mark.parametrize("name", BASELINES)
def test_free_flight_passes_the_command_through(name):
    env = _env(name, seconds=0.2)
    env.reset(seed=0, options={"position": [3.0, 2.5, 1.5], "velocity": [0, 0, 0]})
    action = np.array([0.0, 0.0, 0.1], dtype=np.float32)
    _, _, _, _, info = env.step(action)
    assert info["shield"]["intervened"] is False
    assert info["shield"]["action"] is action


# ------------------------------------------------------------------------------------------ the pieces
def test_stop_brakes_against_the_horizontal_velocity_at_full_tilt():
    limits = np.array([1.0, 0.4, 0.4])
    state = np.zeros(12)
    state[3:5] = [2.0, -1.0]
    np.testing.assert_allclose(brake_command(state, limits, 0.1), [0.0, -0.2, -0.4])
    state[3:5] = [0.05, 0.0]
    assert np.all(brake_command(state, limits, 0.1) == 0.0)


def test_stop_passes_until_the_time_to_collision_is_below_the_threshold():
    env = _env(ShieldConfig.load("stop").replace(stop_ttc=0.5))
    records, collided, _ = _fly(env, [0, 0, 1], [1.0, 2.5, 1.5])
    k = next(i for i, r in enumerate(records) if r["intervened"])
    assert k > 0 and records[k]["time_to_collision"] < 0.5
    assert all(r["time_to_collision"] >= 0.5 for r in records[:k])
    assert not collided


def test_cp_ray_distances_to_a_wall():
    wall = np.array([[[2.0, -5.0, -5.0], [2.0, -5.0, 5.0], [2.0, 5.0, -5.0]]])  # x = 2, normal -x
    assert np.dot(np.cross(wall[0, 1] - wall[0, 0], wall[0, 2] - wall[0, 0]), [-1, 0, 0]) > 0
    v0, e1, e2 = wall[:, 0], wall[:, 1] - wall[:, 0], wall[:, 2] - wall[:, 0]
    dirs = bin_directions(4)  # +x, +y, -x, -y, up, down
    d = ray_distances(np.zeros(3), dirs, v0, e1, e2, 0.1)
    assert d[0] == pytest.approx(2.0)
    assert np.all(np.isinf(d[1:]))
    inside = ray_distances(np.array([2.05, 0.0, 0.0]), dirs, v0, e1, e2, 0.1)  # behind the plane, in the layer
    assert inside[0] == 0.0


def test_cp_maps_its_steady_state_back_to_the_command():
    env = _env("cp")
    env.reset(seed=0, options={"position": [3.0, 2.5, 1.5]})
    filt = env.filter
    command = np.array([0.0, -0.1, 0.2])
    sp = filt.velocity_setpoint(command)
    state = np.zeros(12)
    state[3:6] = sp
    roll, pitch = filt._tilt_for(state, sp[:2])
    np.testing.assert_allclose([roll, pitch], command[1:], atol=1e-9)


def test_cp_slows_the_setpoint_near_a_wall_and_not_far_from_it():
    env = _env("cp")
    env.reset(seed=0, options={"position": [3.0, 2.5, 1.5]})
    filt = env.filter
    state = np.zeros(12)
    state[:3] = [5.0, 2.5, 1.5]  # 1 m from the x = 6 m wall: 0.7 m beyond r, 0.4 m beyond r + cp_dist
    decision = filt.decide(state, np.array([0.0, 0.0, 0.4]))
    assert decision.intervened and decision.command[2] < 0.4
    state[:3] = [3.0, 2.5, 1.5]
    assert not filt.decide(state, np.array([0.0, 0.0, 0.1])).intervened


def test_cbf_solution_satisfies_every_barrier_halfspace():
    env = _env("cbf")
    env.reset(seed=0, options={"position": [3.0, 2.5, 1.5]})
    filt = env.filter
    state = np.zeros(12)
    state[:3] = [5.0, 2.5, 1.5]
    state[3] = 0.5
    command = np.array([0.0, 0.0, 0.4])
    decision = filt.decide(state, command)
    assert decision.intervened and not decision.fallback
    A, b = filt.halfspaces(state, command)
    assert np.all(A @ decision.delta_u >= b - 1e-9)
    assert decision.delta_u_cost == pytest.approx(float(decision.delta_u @ filt.R @ decision.delta_u))


# ------------------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "changes, field",
    [
        ({"method": "pid"}, "method"),
        ({"method": "stop", "stop_ttc": 2.0}, "stop_ttc"),
        ({"stop_ttc": 0.0}, "stop_ttc"),
        ({"stop_speed": -0.1}, "stop_speed"),
        ({"cp_dist": -1.0}, "cp_dist"),
        ({"cp_bins": 2}, "cp_bins"),
        ({"cp_accel": 0.0}, "cp_accel"),
        ({"cp_guide_angle": 2.0}, "cp_guide_angle"),
        ({"cbf_alpha": 0.0}, "cbf_alpha"),
        ({"cbf_alpha2": -1.0}, "cbf_alpha2"),
        ({"cbf_max_constraints": 0}, "cbf_max_constraints"),
        ({"cbf_range": 0.0}, "cbf_range"),
    ],
)
def test_bad_baseline_parameters_name_the_field(changes, field):
    with pytest.raises(ValueError, match=field):
        ShieldConfig.load({"method": "stop", **changes} if "method" not in changes else changes)


def test_bad_override_on_the_wrapper_names_the_field():
    with pytest.raises(ValueError, match="cbf_alpha"):
        ACAShield(gymnasium.make("ACARoom-v0", room=EMPTY_ROOM), config="cbf", cbf_alpha=-1.0)


def test_filter_class_rejects_an_unknown_method():
    with pytest.raises(ValueError, match="method"):
        filter_class("pid")


def test_stop_threshold_beyond_tau_only_matters_for_stop():
    assert ShieldConfig.load("default").replace(tau=0.5).tau == 0.5  # aca: stop_ttc is not used
    with pytest.raises(ValueError, match="stop_ttc"):
        ShieldConfig.load("stop").replace(tau=0.5)
