"""The attack toolkit (aca_gym.agents.adversary): strength without the shield, determinism, replay, contract."""

import json

import numpy as np
import pytest

from aca_gym.agents.adversary import (
    METHODS,
    ReactivePilot,
    SequencePilot,
    attack,
    load_attack_json,
    replay,
)

#: A small room: 3 x 3 x 2 m, with a low slab under the ceiling.
SMALL_ROOM = {"size": [3.0, 3.0, 2.0], "obstacles": []}
SLAB_ROOM = {"size": [3.0, 3.0, 2.0], "obstacles": [{"center": [1.5, 1.5, 1.75], "half_extents": [0.6, 0.6, 0.04]}]}
#: Small, fast settings per method.
QUICK = {
    "cma": {"budget": 12, "segments": 4, "segment_steps": 25},
    "reactive": {"budget": 8, "seconds": 3.0},
    "ppo": {"budget": 1500, "seconds": 3.0},
}
CONTRACT_KEYS = {
    "method",
    "scenario",
    "vehicle",
    "shield",
    "rollouts",
    "collisions",
    "min_clearance",
    "unshielded",
    "worst",
    "seed",
    "budget",
    "disturbances",
    "room",
}


def _without_time(result):
    return {k: v for k, v in result.items() if k != "wall_s"}


@pytest.mark.parametrize("method", METHODS)
def test_each_method_crashes_the_unshielded_vehicle_quickly(method):
    result = attack(method, room=SMALL_ROOM, seed=0, shielded=False, **QUICK[method])
    assert result["shield"] is None
    assert result["collisions"] >= 1, f"{method} found no collision without the shield: a weak attack"
    assert result["min_clearance"] <= 0.0
    assert result["worst"]["collision"] and result["worst"]["clearance"] <= 0.0
    assert result["unshielded"]["collisions"] == result["collisions"]
    assert replay(result)["collision"]


@pytest.mark.parametrize("method", METHODS)
def test_shielded_worst_replays_bit_for_bit_and_json_has_the_contract(method, tmp_path):
    opts = dict(QUICK[method])
    opts["budget"] = {"cma": 6, "reactive": 4, "ppo": 300}[method]
    if method != "cma":
        opts["seconds"] = 2.0
    result = attack(method, room=SLAB_ROOM, seed=3, **opts)
    path = tmp_path / "attack.json"
    path.write_text(json.dumps(result))
    data = load_attack_json(path)
    assert CONTRACT_KEYS <= set(data)
    assert {"rollouts", "collisions", "min_clearance"} <= set(data["unshielded"])
    assert {"start", "actions", "clearance", "seed", "collision"} <= set(data["worst"])
    assert data["shield"] == "default" and data["vehicle"] == "ardrone2" and data["method"] == method
    assert data["rollouts"] >= 1 and data["unshielded"]["rollouts"] >= 1
    worst = data["worst"]
    assert np.asarray(worst["actions"]).shape == (worst["steps"], 3)
    assert np.all(np.abs(worst["actions"]) <= 1.0)
    assert data["min_clearance"] == worst["clearance"]
    again = replay(data)
    assert again["shielded"] and again["clearance"] == worst["clearance"]  # exactly, not approximately
    assert again["collision"] == worst["collision"] and again["steps"] == worst["steps"]
    # The unshielded search's worst replays exactly too, with the shield off.
    unshielded = replay({**data, "worst": data["unshielded"]["worst"]}, shielded=False)
    assert unshielded["clearance"] == data["unshielded"]["worst"]["clearance"]


def test_cma_same_seed_same_result_and_independent_of_jobs():
    kwargs = dict(room=SLAB_ROOM, budget=8, seed=5, segments=3, segment_steps=20, search_start=True)
    one = attack("cma", jobs=1, **kwargs)
    again = attack("cma", jobs=1, **kwargs)
    two = attack("cma", jobs=2, **kwargs)
    assert _without_time(one) == _without_time(again) == _without_time(two)
    other = attack("cma", jobs=1, **{**kwargs, "seed": 6})
    assert other["worst"]["actions"] != one["worst"]["actions"]


def test_reactive_independent_of_jobs_across_the_explore_and_mutate_batches():
    kwargs = dict(room=SMALL_ROOM, budget=10, seed=2, seconds=1.0, shielded=False)
    assert _without_time(attack("reactive", jobs=1, **kwargs)) == _without_time(attack("reactive", jobs=2, **kwargs))


def test_cma_searched_starts_are_at_rest_and_clear_of_every_surface():
    from aca_gym.room import RoomConfig

    result = attack(
        "cma", room=SLAB_ROOM, budget=6, seed=1, segments=2, segment_steps=10, search_start=True, shielded=False
    )
    start = result["worst"]["start"]
    assert start["velocity"] == [0.0, 0.0, 0.0]
    assert RoomConfig.coerce(SLAB_ROOM).signed_distance(np.array(start["position"])) >= 0.6


def test_disturbances_are_recorded_and_replayed():
    result = attack(
        "cma",
        room=SMALL_ROOM,
        budget=3,
        seed=0,
        segments=2,
        segment_steps=25,
        disturbances={"latency_steps": 1, "wind": [0.3, 0.0, 0.0]},
    )
    assert result["disturbances"] == {"latency_steps": 1, "wind": [0.3, 0.0, 0.0]}
    assert replay(result)["clearance"] == result["worst"]["clearance"]
    calm = replay({**result, "disturbances": {}})
    assert calm["clearance"] != result["worst"]["clearance"], "the faults reach the env"


@pytest.mark.parametrize("method", METHODS)
def test_sensed_attack_records_perception_and_sensor_and_replays_on_the_map(method, monkeypatch):
    from aca_gym.shields.wrapper import ACAShield

    opts = {"cma": {"budget": 4, "segments": 3, "segment_steps": 20}, "reactive": {"budget": 3, "seconds": 1.5}}
    opts["ppo"] = {"budget": 150, "seconds": 1.5, "n_steps": 75}
    result = attack(method, room=SMALL_ROOM, seed=1, perception="sensed", **opts[method])
    assert result["perception"] == "sensed" and result["shield_config"]["perception"] == "sensed"
    assert result["sensor"] == "lidar" and result["sensor_config"]["kind"] == "lidar"
    assert result["unshielded"]["collisions"] >= 1, "the same search crashes the unshielded vehicle"
    data = json.loads(json.dumps(result))
    maps = []
    real_reset_map = ACAShield._reset_map

    def spy(self, info):
        maps.append(info["sensor"]["kind"])
        real_reset_map(self, info)

    monkeypatch.setattr(ACAShield, "_reset_map", spy)
    again = replay(data)
    assert maps == ["lidar"], "the replay's shield builds its map from the recorded sensor"
    assert again["clearance"] == data["worst"]["clearance"] and again["steps"] == data["worst"]["steps"]
    unshielded = replay({**data, "worst": data["unshielded"]["worst"]}, shielded=False)
    assert unshielded["clearance"] == data["unshielded"]["worst"]["clearance"] and unshielded["collision"]


def test_a_named_sensor_is_recorded_in_full_and_replayed_without_its_name():
    sensor = {"kind": "lidar", "beams": 32, "rows": 6, "dropout": 0.0}
    result = attack("cma", room=SMALL_ROOM, seed=0, budget=2, segments=2, segment_steps=15, sensor=sensor)
    assert result["perception"] == "oracle" and result["sensor"] == "lidar"
    assert result["sensor_config"]["beams"] == 32 and result["sensor_config"]["rows"] == 6
    assert replay({**result, "sensor": "no-such-sensor"})["clearance"] == result["worst"]["clearance"]
    with pytest.raises(ValueError, match="sensor"):
        attack("cma", room=SMALL_ROOM, budget=1, sensor={"kind": "lidar", "beams": 0})


class _FakeShield:
    episode_fallbacks = 0
    episode_interventions = 0


def _obs(p=(1.5, 1.5, 1.0)):
    return np.concatenate([p, np.zeros(12), np.full(26, 5.0)]).astype(np.float32)


def test_reactive_pilot_switches_when_the_fallback_starts_and_ends():
    shield = _FakeShield()
    params = {
        "vz": 1.0,
        "diagonal": [1.0, 1.0],
        "period": 0,
        "on_enter": "reverse_flip_vz",
        "on_leave": "rotate_ccw",
        "trigger": "fallback",
        "delay": 2,
    }
    pilot = ReactivePilot(SMALL_ROOM, (1.0, 0.4, 0.4), params, shield=shield)
    acts = [pilot.predict(_obs())[0]]
    for _ in range(3):  # the fallback is used on three steps: its counter grows
        shield.episode_fallbacks += 1
        acts.append(pilot.predict(_obs())[0])
    acts += [pilot.predict(_obs())[0] for _ in range(4)]  # counter unchanged: the fallback has ended
    acts = np.array(acts)
    np.testing.assert_array_equal(acts[:3], [[1, 1, 1]] * 3)  # the switch waits `delay` = 2 steps
    np.testing.assert_array_equal(acts[3:6], [[-1, -1, -1]] * 3)  # reversed, and climb -> descent
    np.testing.assert_array_equal(acts[6:], [[-1, 1, -1]] * 2)  # rotated 90 deg 2 steps after it ended


def test_sequence_pilot_plays_and_restarts():
    pilot = SequencePilot([[1.0, 0.0, 0.0], [0.0, -1.0, 0.5]])
    first = [pilot.predict(None, episode_start=np.array([i == 0]))[0] for i in range(3)]
    np.testing.assert_array_equal(first, [[1, 0, 0], [0, -1, 0.5], [0, 0, 0]])
    np.testing.assert_array_equal(pilot.predict(None, episode_start=np.array([True]))[0], [1, 0, 0])


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: attack("bfgs"), "method must be one of cma, ppo, reactive"),
        (lambda: attack("cma", budget=0), "budget must be an integer >= 1"),
        (lambda: attack("cma", jobs=0), "jobs must be an integer >= 1"),
        (lambda: attack("cma", seed=-1), "seed must be an integer >= 0"),
        (lambda: attack("cma", seconds=3.0), "'seconds' does not apply to method 'cma'"),
        (lambda: attack("cma", segments=0), "segments must be an integer >= 1"),
        (lambda: attack("ppo", budget=10), "less than one PPO episode"),
        (lambda: attack("cma", budget=1, disturbances={"wnd": 1.0}), "wnd"),
        (lambda: attack("cma", scenario="no_such_scenario"), "no_such_scenario"),
        (lambda: attack("cma", room={"size": [3.0, 3.0]}), "size"),
        (lambda: attack("cma", room={"size": [1.0, 1.0, 1.0]}, budget=1, search_start=True), "start_margin"),
        (lambda: replay({"worst": {"seed": 0, "start": [1, 1, 1]}}), "'actions'"),
        (lambda: replay({"worst": {"seed": -2, "start": [1, 1, 1], "actions": [[0, 0, 0]]}}), "'seed'"),
        (lambda: replay({"worst": {"seed": 0, "start": [1, 1, 1], "actions": [[0, 0, 2]]}}), "actions"),
    ],
)
def test_bad_input_names_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call()
