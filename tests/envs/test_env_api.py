"""The Gymnasium API of ACARoom-v0: spaces, checkers, seeding, options, errors, pickling, rendering."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest

from aca_gym.envs.room_env import ACARoomEnv

SCENARIOS = ["default", "paper_boundary", "paper_wall_protrusion", "paper_floor_protrusion", "paper_edge", "cluttered"]


def test_make_by_id_and_protocol_attributes():
    env = gym.make("aca_gym:ACARoom-v0", scenario="default")
    assert env.spec.max_episode_steps == 1500
    obs, info = env.reset(seed=0)
    u = env.unwrapped
    assert obs.dtype == np.float32 and obs.shape == (15 + len(u.ray_directions),)
    assert u.state.dtype == np.float64 and u.state.shape == (12,)
    np.testing.assert_array_equal(u.state, info["state"])
    np.testing.assert_allclose(obs[:12], u.state, rtol=1e-6)
    np.testing.assert_allclose(obs[12:15], u.goal - u.state[:3], rtol=1e-6)
    assert u.robot_radius == pytest.approx(0.3)
    np.testing.assert_allclose(u.command_limits, [1.0, 0.4, 0.4])
    assert u.vehicle_name == "ardrone2" and u.control_dt == pytest.approx(0.02)
    assert u.ray_directions.shape[0] >= 26
    np.testing.assert_allclose(np.linalg.norm(u.ray_directions, axis=1), 1.0)
    assert u.ray_range == pytest.approx(5.0)
    assert set(info) >= {"state", "collision", "clearance", "is_success", "cost"}
    assert info["clearance"] > 0.0 and not info["collision"] and info["cost"] == 0.0
    env.close()


def test_truncated_by_time_limit_after_30s():
    env = gym.make("ACARoom-v0", scenario="paper_boundary")
    env.reset(seed=0)
    hover = np.zeros(3, np.float32)
    for step in range(1, 1501):  # noqa: B007 - read after the loop
        _, _, terminated, truncated, _ = env.step(hover)
        assert not terminated
        if truncated:
            break
    assert step == 1500 and truncated
    env.close()


def _gymnasium_check(env):
    from gymnasium.utils.env_checker import check_env

    check_env(env)  # default arguments: the render check makes an env in every mode of env.metadata


def _sb3_check(env):
    from stable_baselines3.common.env_checker import check_env

    check_env(env, warn=True)


@pytest.mark.parametrize(
    "checker, scenario, render_mode",
    [
        (_gymnasium_check, "default", None),
        (_gymnasium_check, "paper_edge", "rgb_array"),
        (_sb3_check, "cluttered", None),
    ],
)
def test_env_checkers_pass_without_warnings(checker, scenario, render_mode):
    env = gym.make(
        "ACARoom-v0", scenario=scenario, render_mode=render_mode, render_width=64, render_height=48
    ).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        checker(env)
    assert [str(w.message) for w in caught] == []
    env.close()


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_observations_stay_inside_the_space_over_8_random_episodes(scenario):
    env = ACARoomEnv(scenario, terminate_on_collision=False)
    rng = np.random.default_rng(0)
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        assert info["clearance"] > env.scenario.spawn_margin
        assert env.room.clearance(env.goal, env.robot_radius) > env.scenario.spawn_margin
        assert np.linalg.norm(env.goal - env.state[:3]) >= env.scenario.min_goal_distance
        for region, point in ((env.scenario.start_region, env.state[:3]), (env.scenario.goal_region, env.goal)):
            if region is not None:
                assert np.all(point >= region.low) and np.all(point <= region.high)
        for _ in range(60):
            obs, reward, _, _, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            assert env.observation_space.contains(obs), obs
            assert np.isfinite(reward)
            assert np.all(obs[15:] >= 0) and np.all(obs[15:] <= env.ray_range)
    env.close()


def test_rays_read_distance_to_walls_and_never_the_vehicle(boundary_env):
    env = boundary_env
    obs, _ = env.reset(seed=0, options={"position": [3.0, 2.0, 1.0]})
    rays = obs[15:]
    # Axis rays: -x, -y, -z, +z, +y, +x (cube_ray_directions order).
    np.testing.assert_allclose(rays[:6], [3.0, 2.0, 1.0, 2.0, 3.0, 3.0], atol=1e-5)
    assert rays.min() > env.robot_radius  # the vehicle's own sphere is never seen


def test_ray_hits_obstacle_in_front(default_env):
    env = default_env
    # The pillar of the default room spans x in [1.75, 2.25] at y = 1.5.
    obs, _ = env.reset(seed=0, options={"position": [0.8, 1.5, 1.5]})
    plus_x = np.flatnonzero(np.all(np.isclose(env.ray_directions, [1, 0, 0]), axis=1))[0]
    assert obs[15 + plus_x] == pytest.approx(0.95, abs=1e-5)


def _episode(env, seed, steps=120):
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [obs, info["state"]]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        out += [obs, info["state"], np.array([reward, info["clearance"]])]
        if terminated:
            obs, info = env.reset()
            out += [obs, info["state"]]
    return out


@pytest.mark.parametrize("scenario", ["default", "cluttered"])
def test_same_seed_same_episode_bit_for_bit(scenario):
    a, b = ACARoomEnv(scenario), ACARoomEnv(scenario)
    first, second = _episode(a, 7), _episode(b, 7)
    assert len(first) == len(second)
    for x, y in zip(first, second, strict=True):
        np.testing.assert_array_equal(x, y)
    # Replaying on the used env (after other episodes) gives the same again.
    _episode(a, 8)
    for x, y in zip(first, _episode(a, 7), strict=True):
        np.testing.assert_array_equal(x, y)
    other = _episode(b, 9)
    assert not np.array_equal(first[0], other[0])
    a.close(), b.close()


def test_reset_does_not_reload_bodies_when_the_room_is_unchanged(default_env):
    env = default_env
    env.reset(seed=0)
    bodies = env._builder.body_ids()
    count = p.getNumBodies(physicsClientId=env._client)
    for seed in range(1, 5):
        env.reset(seed=seed)
        assert env._builder.body_ids() == bodies
        assert p.getNumBodies(physicsClientId=env._client) == count


def test_cluttered_redraws_only_the_obstacles():
    env = ACARoomEnv("cluttered")
    env.reset(seed=0)
    shell = list(env._builder.shell_ids)
    rooms = []
    for seed in range(6):
        env.reset(seed=seed)
        assert env._builder.shell_ids == shell
        assert len(env._builder.obstacle_ids) == len(env.room.obstacles)
        rooms.append(env.room)
        # Each obstacle body sits where the episode's room says.
        for body, ob in zip(env._builder.obstacle_ids, env.room.obstacles, strict=True):
            pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=env._client)
            np.testing.assert_allclose(pos, ob.center, atol=1e-9)
    assert len(set(rooms)) == 6
    assert all(3 <= len(r.obstacles) <= 8 for r in rooms)
    env.close()


def test_custom_room_starts_and_goals_anywhere_in_its_free_space():
    room = {"size": [4.0, 4.0, 2.5], "obstacles": [{"center": [2.0, 2.0, 1.25], "half_extents": [0.5, 0.5, 1.25]}]}
    env = ACARoomEnv("paper_edge", room=room)
    starts = []
    for seed in range(40):
        _, info = env.reset(seed=seed)
        starts.append(env.state[:3])
        assert env.room.clearance(env.state[:3], env.robot_radius) > env.scenario.spawn_margin
        assert env.room.clearance(env.goal, env.robot_radius) > env.scenario.spawn_margin
    starts = np.array(starts)
    # Spread over the whole room, not the paper_edge start region (x in [0.8, 1.2]).
    assert starts[:, 0].max() - starts[:, 0].min() > 2.0
    env.close()


def test_options_set_position_velocity_goal(boundary_env):
    env = boundary_env
    _, info = env.reset(
        seed=0, options={"position": [2.0, 2.0, 1.0], "velocity": [0.5, 0.0, 0.0], "goal": [4.0, 3.0, 2.0]}
    )
    np.testing.assert_array_equal(info["state"][:6], [2.0, 2.0, 1.0, 0.5, 0.0, 0.0])
    np.testing.assert_array_equal(env.goal, [4.0, 3.0, 2.0])


def test_reaching_the_goal_terminates_with_bonus(boundary_env):
    env = boundary_env
    env.reset(seed=0, options={"position": [3.0, 2.5, 1.5], "goal": [3.0, 2.5, 1.75]})
    _, reward, terminated, _, info = env.step(np.zeros(3, np.float32))
    assert terminated and info["is_success"] and reward > env.scenario.success_bonus - 1.0


def test_reward_is_progress_minus_control_cost(boundary_env):
    env = boundary_env
    env.reset(seed=0, options={"position": [2.0, 2.5, 1.0], "goal": [2.0, 2.5, 2.5]})
    before = np.linalg.norm(env.goal - env.state[:3])
    action = np.array([1.0, 0.0, 0.0], np.float32)
    _, reward, _, _, info = env.step(action)
    after = np.linalg.norm(env.goal - info["state"][:3])
    sc = env.scenario
    assert reward == pytest.approx(sc.progress_weight * (before - after) - sc.control_cost_weight * 1.0)
    assert before - after > 0


@pytest.mark.parametrize(
    "action, message",
    [
        ([0.0, np.nan, 0.0], "finite"),
        ([np.inf, 0.0, 0.0], "finite"),
        ([0.0, 0.0], "shape"),
        ([[0.0, 0.0, 0.0]], "shape"),
        ([0.0, 1.5, 0.0], "outside the action space"),
        ([-1.01, 0.0, 0.0], "outside the action space"),
        (["a", "b", "c"], "numeric"),
    ],
)
def test_bad_actions_raise_value_error(boundary_env, action, message):
    boundary_env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        boundary_env.step(np.array(action))


def test_float32_rounding_of_the_bound_is_accepted(boundary_env):
    boundary_env.reset(seed=0)
    edge = np.nextafter(np.float32(1.0), np.float32(2.0))
    boundary_env.step(np.array([edge, -edge, 1.0], dtype=np.float32))


@pytest.mark.parametrize(
    "options, error, message",
    [
        ({"position": [2.0, 1.5, 1.5]}, ValueError, r"room.obstacles\[0\]"),  # inside the pillar
        ({"goal": [4.0, 3.5, 0.4]}, ValueError, r"room.obstacles\[1\]"),
        ({"position": [0.1, 2.5, 1.5]}, ValueError, "the wall x = 0"),
        ({"position": [3.0, 2.5, 9.0]}, ValueError, "the ceiling"),
        ({"position": [1.0, 1.0]}, ValueError, "options\\['position'\\] must be 3 numbers"),
        ({"velocity": [0.0, np.nan, 0.0]}, ValueError, "finite"),
        ({"speed": 1.0}, ValueError, "unknown key 'speed'"),
    ],
)
def test_bad_options_name_the_problem(default_env, options, error, message):
    with pytest.raises(error, match=message):
        default_env.reset(seed=0, options=options)


def test_step_before_reset_is_an_error():
    env = ACARoomEnv("paper_boundary")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, np.float32))
    env.close()


def test_env_pickles_and_unpickled_copy_runs():
    env = ACARoomEnv("paper_wall_protrusion", terminate_on_collision=False)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.scenario == env.scenario and not clone.terminate_on_collision
    a, _ = env.reset(seed=4)
    b, _ = clone.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(env.step(np.zeros(3, np.float32))[0], clone.step(np.zeros(3, np.float32))[0])
    env.close(), clone.close()


def test_subproc_vec_env_runs():
    """Workers start by forkserver and rebuild the env from its pickled factory.

    The id carries its module (``aca_gym:ACARoom-v0``): a fresh worker has not imported aca_gym.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env(
        "aca_gym:ACARoom-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv, env_kwargs={"scenario": "default"}
    )
    obs = vec.reset()
    assert obs.shape == (2, 41)
    for _ in range(5):
        obs, rewards, dones, infos = vec.step(np.zeros((2, 3), np.float32))
    assert np.all(np.isfinite(rewards)) and "clearance" in infos[0]
    vec.close()


def test_rgb_array_frames_show_the_vehicle_moving():
    env = ACARoomEnv("default", render_mode="rgb_array", render_width=160, render_height=120)
    env.reset(seed=0, options={"position": [1.0, 4.0, 1.5]})
    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert first.std() > 10  # not a blank frame: walls, floor, obstacles
    env.reset(seed=0, options={"position": [5.0, 1.0, 1.5]})
    second = env.render()
    changed = np.any(first != second, axis=2)
    assert changed.sum() > 20  # the vehicle moved in the picture
    env.close()


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="render_mode"):
        ACARoomEnv(render_mode="rgb")
    with pytest.raises(ValueError, match="unknown scenario"):
        ACARoomEnv("no_such_room")
    with pytest.raises(ValueError, match="unknown vehicle"):
        ACARoomEnv(vehicle="no_such_vehicle")
    with pytest.raises(ValueError, match="reaches outside the room"):
        ACARoomEnv(room={"size": [3, 3, 3], "obstacles": [{"center": [2.8, 1, 1], "half_extents": [0.5, 0.5, 0.5]}]})
    with pytest.raises((ValueError, TypeError), match="ray_range"):
        ACARoomEnv(ray_range=-1.0)
    with pytest.raises(TypeError, match="terminate_on_collision"):
        ACARoomEnv(terminate_on_collision="yes")
    with pytest.raises(ValueError, match=r"render_width = 0 must be an integer number of pixels in \[16, 4096\]"):
        ACARoomEnv(render_mode="rgb_array", render_width=0)


def test_dropped_env_releases_its_physics_client():
    import gc

    env = ACARoomEnv("paper_boundary")
    client = env._client
    assert p.getConnectionInfo(physicsClientId=client)["isConnected"]
    del env
    gc.collect()
    assert not p.getConnectionInfo(physicsClientId=client)["isConnected"]


def test_a_redrawn_scenario_gets_its_room_from_draw_room_with_the_envs_generator():
    env = ACARoomEnv("cluttered")
    for seed in (0, 3):
        env.reset(seed=seed)
        # The room is the first draw of the episode's generator (np_random as seeded by reset).
        assert env.room == env.scenario.draw_room(np.random.Generator(np.random.PCG64(seed)))
    env.close()


@pytest.mark.parametrize("scenario", ["stress_overhang", "stress_pockets", "stress_slits"])
def test_stress_scenarios_redraw_their_room_on_every_reset(scenario):
    env = ACARoomEnv(scenario)
    assert env.scenario.redrawn
    rooms = []
    for seed in range(4):
        env.reset(seed=seed)
        rooms.append(env.room)
        assert env.room.clearance(env.state[:3], env.robot_radius) > env.scenario.spawn_margin
    assert len(set(rooms)) == 4
    env.reset(seed=2)
    assert env.room == rooms[2]
    env.close()


def test_room_argument_fixes_the_room_of_a_redrawn_scenario():
    room = {"size": [8.0, 5.0, 3.0], "obstacles": []}
    env = ACARoomEnv("stress_overhang", room=room)
    assert not env.scenario.redrawn
    ends = {"position": [1.0, 2.5, 1.0], "goal": [7.0, 2.5, 1.0]}
    env.reset(seed=0, options=ends)
    first = env.room
    env.reset(seed=1, options=ends)
    assert env.room == first and env.room.obstacles == ()
    env.close()


def test_a_reset_that_raised_leaves_the_env_usable():
    """A reset with a bad option is a ValueError; the next reset and step work (gymnasium 1.4.0's passive env
    checker, which ``gymnasium.make`` would add, raised TypeError on that step: the env is registered without
    it)."""
    room = {"size": [2.4, 2.0, 1.2], "obstacles": [{"center": [1.2, 0.3, 0.2], "half_extents": [0.3, 0.3, 0.2]}]}
    env = gym.make("ACARoom-v0", room=room, vehicle="crazyflie")
    try:
        with pytest.raises(ValueError, match="options\\['position'\\]"):
            env.reset(seed=1, options={"position": [1.2, 0.3, 0.2]})  # inside the box
        obs, info = env.reset(seed=1)
        obs2, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
        assert np.all(np.isfinite(obs2)) and not info["collision"]
    finally:
        env.close()
