"""Faults (``disturbances=``): each does what it says, is deterministic per seed, recorded, and validated."""

import gymnasium as gym
import numpy as np
import pytest

import aca_gym  # noqa: F401 - registers ACARoom-v0
from aca_gym.constants import GRAVITY
from aca_gym.disturbances import DisturbanceConfig
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.scenario import ScenarioConfig

HOVER = np.zeros(3, np.float32)
#: A long, tall room, so that drifting and sinking vehicles stay clear of the walls.
HANGAR = {"size": [40.0, 8.0, 10.0], "obstacles": []}


def _fly(env, actions, seed=0, position=(2.0, 4.0, 5.0)):
    """Reset at ``position`` (m) and apply ``actions``; return the observations and infos of every step."""
    obs, info = env.reset(seed=seed, options={"position": list(position)})
    observations, infos = [obs], [info]
    for action in actions:
        obs, _, _, _, info = env.step(np.asarray(action, np.float32))
        observations.append(obs)
        infos.append(info)
    return np.array(observations), infos


def _true_states(infos):
    return np.array([info["true_state"] for info in infos])


def _hangar(disturbances=None, vehicle=None):
    return ACARoomEnv("paper_boundary", room=HANGAR, disturbances=disturbances, vehicle=vehicle)


def test_wind_pushes_the_vehicle_downwind_to_the_drag_limited_speed():
    wind = 0.5  # N along +x
    env = _hangar({"wind": [wind, 0.0, 0.0]})
    _, infos = _fly(env, [HOVER] * 400, position=(2.0, 4.0, 5.0))
    states = _true_states(infos)
    cfg = env.vehicle
    # Level hover: the wind is balanced by the linear drag k_drag m v alone.
    assert states[-1, 3] == pytest.approx(wind / (cfg.drag_coefficient * cfg.mass), rel=0.01)
    assert states[-1, 0] > 2.0 + 5.0 and abs(states[-1, 1] - 4.0) < 0.01 and abs(states[-1, 2] - 5.0) < 0.01
    env.close()


def test_drag_scale_lowers_the_top_speed_at_full_pitch():
    env = _hangar({"drag_scale": 2.0})
    _, infos = _fly(env, [[0.0, 0.0, 1.0]] * 250, position=(2.0, 4.0, 5.0))
    cfg = env.vehicle
    top = GRAVITY * np.tan(cfg.tilt_max) / (2.0 * cfg.drag_coefficient)
    assert _true_states(infos)[-1, 3] == pytest.approx(top, rel=0.02)
    env.close()


@pytest.mark.parametrize("latency", [1, 3])
def test_latency_delays_the_response_by_exactly_k_cycles(latency):
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (60, 3))
    late = _hangar({"latency_steps": latency})
    prompt = _hangar()
    _, late_infos = _fly(late, actions)
    # The delayed vehicle flies the commands after `latency` cycles of hover, and only then.
    _, prompt_infos = _fly(prompt, np.vstack([np.zeros((latency, 3)), actions[:-latency]]))
    np.testing.assert_array_equal(_true_states(late_infos), _true_states(prompt_infos))
    _, undelayed = _fly(prompt, actions)
    assert not np.array_equal(_true_states(late_infos), _true_states(undelayed))
    # A reset refills the queue with hover commands.
    _, again = _fly(late, actions)
    np.testing.assert_array_equal(_true_states(again), _true_states(late_infos))
    late.close(), prompt.close()


def test_state_noise_has_the_asked_std_and_the_truth_stays_clean():
    noise = {"position": 0.01, "velocity": 0.02, "attitude": 0.005, "rate": 0.03}
    noisy, clean = _hangar({"state_noise": noise}), _hangar()
    actions = np.random.default_rng(2).uniform(-1, 1, (800, 3)) * 0.3
    obs, infos = _fly(noisy, actions)
    clean_obs, clean_infos = _fly(clean, actions)
    shown = np.array([info["state"] for info in infos])
    truth = _true_states(infos)
    errors = (shown - truth).reshape(len(infos), 4, 3)
    np.testing.assert_allclose(errors.std(axis=(0, 2)), list(noise.values()), rtol=0.06)
    np.testing.assert_allclose(errors.mean(axis=(0, 2)), 0.0, atol=3 * 0.03 / np.sqrt(errors[:, 0].size))
    # The truth, the clearance, the reward inputs and the rays are the noise-free run's, bit for bit.
    np.testing.assert_array_equal(truth, _true_states(clean_infos))
    for key in ("clearance", "goal_distance", "collision"):
        assert [i[key] for i in infos] == [i[key] for i in clean_infos]
    np.testing.assert_array_equal(obs[:, 15:], clean_obs[:, 15:])
    # The policy sees the noisy state: observation, info["state"] and env.state agree.
    np.testing.assert_array_equal(obs[:, :12], shown.astype(np.float32))
    np.testing.assert_allclose(obs[-1, 12:15], noisy.goal - shown[-1, :3], rtol=1e-6)
    np.testing.assert_array_equal(noisy.state, shown[-1])
    assert all(noisy.observation_space.contains(o) for o in obs)
    noisy.close(), clean.close()


def test_heavier_vehicle_sinks_under_hover_until_the_vz_loop_balances_it():
    scale = 1.2
    env = _hangar({"mass_scale": scale})
    _, infos = _fly(env, [HOVER] * 150, position=(20.0, 4.0, 8.0))
    states = _true_states(infos)
    cfg = env.vehicle
    # The controller assumes the nominal mass m: m (g - k_p1 v_z) = scale m g at the steady sink rate.
    assert states[-1, 5] == pytest.approx(-GRAVITY * (scale - 1.0) / cfg.vz_gain, rel=0.005)
    assert states[10, 5] > states[-1, 5] and states[-1, 2] < 8.0 - 1.0
    env.close()


def test_weaker_rotors_sink_under_hover():
    scale = 0.9
    env = _hangar({"thrust_scale": scale})
    _, infos = _fly(env, [HOVER] * 150, position=(20.0, 4.0, 8.0))
    cfg = env.vehicle
    k_p1, k_drag = cfg.vz_gain, cfg.drag_coefficient
    # scale m (g - k_p1 v_z + k_drag v_z) - k_drag m v_z = m g at the steady sink rate.
    expected = GRAVITY * (scale - 1.0) / (scale * (k_p1 - k_drag) + k_drag)
    assert _true_states(infos)[-1, 5] == pytest.approx(expected, rel=0.005)
    env.close()


@pytest.mark.parametrize("rotor, signs", [(0, (-1, 1, -1)), (1, (-1, -1, 1))])
def test_motor_failure_rolls_pitches_and_yaws_the_vehicle(rotor, signs):
    # Rotor 0 sits at (+d, +d) and spins with yaw sign +1, rotor 1 at (-d, +d) with -1 (vehicle.rotor_layout).
    env = _hangar({"motor_failure": 0.3, "failed_rotor": rotor})
    _, infos = _fly(env, [HOVER] * 100)
    attitude = _true_states(infos)[-1, 6:9]
    assert np.all(np.abs(attitude) > 0.02)
    np.testing.assert_array_equal(np.sign(attitude), signs)
    healthy = _hangar()
    _, infos = _fly(healthy, [HOVER] * 100)
    assert np.abs(_true_states(infos)[:, 6:9]).max() < 1e-9
    env.close(), healthy.close()


def test_gusts_are_horizontal_bounded_held_for_their_period_and_push():
    env = _hangar({"gust": 0.4, "gust_period": 0.5})
    _, infos = _fly(env, [HOVER] * 200)
    forces = np.array([info["disturbances"]["gust_force"] for info in infos])
    assert np.all(forces[:, 2] == 0.0) and np.all(np.linalg.norm(forces, axis=1) <= 0.4)
    # Each gust acts for 25 cycles (0.5 s): infos[0] is the reset's, which steps 1-25 fly; step 26 the next.
    changes = np.flatnonzero(np.any(np.diff(forces, axis=0) != 0.0, axis=1)) + 1
    np.testing.assert_array_equal(changes, np.arange(26, 201, 25))
    assert np.linalg.norm(_true_states(infos)[-1, :2] - [2.0, 4.0]) > 0.05
    env.close()


FAULTS = {"gust": 0.3, "latency_steps": 2, "state_noise": 0.01, "mass_scale": 1.1, "wind": [0.1, 0.0, 0.0]}


def test_faults_are_deterministic_per_seed_and_leave_the_draws_of_the_seed_alone():
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (80, 3)).astype(np.float32)

    def run(env, seed):
        obs, info = env.reset(seed=seed)
        out = [obs, info["state"], env.goal.copy(), info["true_state"][:3], np.array(env.room.obstacle_arrays[0])]
        for a in actions:
            obs, reward, terminated, _, info = env.step(a)
            out += [obs, np.array([reward]), info["disturbances"]["gust_force"]]
            if terminated:
                break
        return out

    a, b = ACARoomEnv("cluttered", disturbances=FAULTS), ACARoomEnv("cluttered", disturbances=FAULTS)
    first = run(a, 5)
    for x, y in zip(first, run(b, 5), strict=True):
        np.testing.assert_array_equal(x, y)
    run(a, 6)
    for x, y in zip(first, run(a, 5), strict=True):  # a used env gives the same again
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(first[-1], run(b, 6)[-1])
    # Switching faults on does not change the room, the start or the goal drawn for a seed.
    plain = ACARoomEnv("cluttered")
    for seed in range(5):
        plain.reset(seed=seed)
        _, info = a.reset(seed=seed)
        assert plain.room == a.room
        np.testing.assert_array_equal(plain.goal, a.goal)
        np.testing.assert_array_equal(plain.state[:3], info["true_state"][:3])
    a.close(), b.close(), plain.close()


def test_info_records_the_disturbances_and_the_truth():
    env = gym.make("ACARoom-v0", scenario="default", disturbances=FAULTS)
    _, info = env.reset(seed=0)
    expected = DisturbanceConfig.load(FAULTS).to_dict()
    assert {k: list(v) if isinstance(v, tuple) else v for k, v in info["disturbances"]["config"].items()} == expected
    assert info["disturbances"]["gust_force"].shape == (3,)
    assert info["true_state"].dtype == np.float64 and info["true_state"].shape == (12,)
    assert env.unwrapped.disturbances == DisturbanceConfig.load(FAULTS)
    env.close()
    plain = ACARoomEnv("default")
    _, info = plain.reset(seed=0)
    assert info["disturbances"]["config"]["latency_steps"] == 0
    np.testing.assert_array_equal(info["true_state"], info["state"])
    np.testing.assert_array_equal(info["disturbances"]["gust_force"], np.zeros(3))
    plain.close()


def test_the_scenario_block_applies_and_the_argument_replaces_it():
    scenario = ScenarioConfig.load("paper_boundary").replace(
        room=HANGAR, start_region=None, goal_region=None, disturbances={"wind": [0.0, 0.5, 0.0]}
    )
    windy = ACARoomEnv(scenario)
    assert windy.disturbances.wind == (0.0, 0.5, 0.0)
    _, infos = _fly(windy, [HOVER] * 50)
    assert _true_states(infos)[-1, 4] > 0.3
    calm = ACARoomEnv(scenario, disturbances={})
    assert not calm.disturbances.active and calm.scenario.disturbances == DisturbanceConfig()
    _, infos = _fly(calm, [HOVER] * 50)
    assert abs(_true_states(infos)[-1, 4]) < 1e-9
    windy.close(), calm.close()


@pytest.mark.parametrize(
    "disturbances, error, message",
    [
        ({"wnd": [1, 0, 0]}, ValueError, "unknown key 'wnd'"),
        ({"gust": -1.0}, ValueError, "DisturbanceConfig.gust"),
        ({"latency_steps": 1.5}, TypeError, "latency_steps"),
        ({"motor_failure": 2.0}, ValueError, "motor_failure"),
        ({"failed_rotor": 4}, ValueError, "failed_rotor"),
        ({"state_noise": {"pos": 0.1}}, ValueError, "unknown key 'pos'"),
        ({"wind": [1.0, 0.0]}, ValueError, "wind"),
        (3.0, TypeError, "DisturbanceConfig"),
    ],
)
def test_bad_disturbances_are_named(disturbances, error, message):
    with pytest.raises(error, match=message):
        ACARoomEnv("paper_boundary", disturbances=disturbances)


def test_disturbed_env_pickles_with_its_faults():
    import pickle

    env = ACARoomEnv("paper_boundary", disturbances=FAULTS)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.disturbances == env.disturbances
    a, _ = env.reset(seed=4)
    b, _ = clone.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    env.close(), clone.close()
