"""On-board sensors (``sensor=``, contract 8): the ray form, ranges against exact geometry, noise, dropout, rate,
determinism, an unchanged env, validation and pickling."""

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import aca_gym  # noqa: F401 - registers ACARoom-v0
from aca_gym.envs.onboard_sensors import DEPTH_NEAR, camera_directions, lidar_directions
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.scenario import ScenarioConfig
from aca_gym.sensor_config import SensorConfig
from aca_gym.vehicle import VehicleConfig

EMPTY = {"size": [6.0, 5.0, 3.0], "obstacles": []}
BOX = {"center": [3.5, 2.0, 1.2], "half_extents": [0.4, 0.6, 0.5], "yaw": 0.0}
ONE_BOX = {"size": [6.0, 5.0, 3.0], "obstacles": [BOX]}
CLEAN = {"noise_std": 0.0, "dropout": 0.0}
KINDS = ("lidar", "depth")
#: float32 depth-buffer spacing near 1 (the buffer's resolution), for the depth camera's range tolerance.
_BUFFER_ULP = 2.0**-24


def _env(kind, room=None, scenario="default", **sensor):
    return ACARoomEnv(scenario, room=room, sensor={"kind": kind, **sensor})


def _fly(env, steps, seed=0, options=None):
    """Reset and take ``steps`` seeded random actions (stopping at the end of the episode); the infos and
    observations of reset and every step."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed, options=options)
    observations, infos = [obs], [info]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 3).astype(np.float32))
        observations.append(obs)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, infos


def _box_room_ranges(origin, directions, size, boxes, max_range):
    """Reference ranges (m): the first surface of an axis-aligned room and unyawed boxes, by the slab method
    written out here in numpy (independent of the env's casters)."""
    size = np.asarray(size, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / directions
        walls = np.where(directions > 0, (size - origin) * inv, np.where(directions < 0, -origin * inv, np.inf))
        t = np.minimum(walls.min(axis=1), max_range)
        for centre, half in boxes:
            lo = (np.asarray(centre) - half - origin) * inv
            hi = (np.asarray(centre) + half - origin) * inv
            near = np.nanmax(np.minimum(lo, hi), axis=1)
            far = np.nanmin(np.maximum(lo, hi), axis=1)
            hit = (near <= far) & (near >= 0.0)
            t = np.where(hit, np.minimum(t, near), t)
    return t


def _depth_tolerance(ranges, max_range):
    """The depth buffer's resolution (m) at each range, times 4: one float32 step of the buffer moves the eye
    depth by about ``z^2 (f - n) / (f n)`` and the range by that times the pixel's ray scale."""
    return 4.0 * ranges**2 * (max_range - DEPTH_NEAR) / (max_range * DEPTH_NEAR) * _BUFFER_ULP + 1e-9


# ---------------------------------------------------------------------------------------------- the ray form
@pytest.mark.parametrize("kind", KINDS)
def test_every_frame_has_the_ray_form(kind):
    env = _env(kind)
    _, infos = _fly(env, 12)
    cfg = env.unwrapped.sensor_config
    assert isinstance(cfg, SensorConfig) and cfg.kind == kind
    for info in infos:
        s = info["sensor"]
        assert set(s) == {"kind", "fresh", "time", "origin", "directions", "ranges", "max_range", "noise_std"}
        assert s["kind"] == kind and s["max_range"] == cfg.max_range
        assert s["origin"].dtype == np.float64 and s["origin"].shape == (3,)
        assert s["directions"].dtype == np.float64 and s["directions"].shape == (cfg.rays, 3)
        assert s["ranges"].dtype == np.float64 and s["ranges"].shape == (cfg.rays,)
        np.testing.assert_allclose(np.linalg.norm(s["directions"], axis=1), 1.0, atol=1e-12)
        finite = s["ranges"][~np.isnan(s["ranges"])]
        assert np.all((finite >= 0.0) & (finite <= cfg.max_range))
        assert not s["ranges"].flags.writeable and not s["directions"].flags.writeable
    fresh = [info for info in infos if info["sensor"]["fresh"]]
    for info in fresh:  # rays start at the true vehicle centre of the frame's step
        np.testing.assert_array_equal(info["sensor"]["origin"], info["true_state"][:3])
    env.close()


def test_lidar_layout_rows_by_elevation_then_azimuth():
    cfg = SensorConfig.load({"kind": "lidar", "beams": 16, "rows": 3, "elevation": [-0.4, 0.2]})
    dirs = lidar_directions(cfg).reshape(3, 16, 3)
    np.testing.assert_allclose(np.arcsin(dirs[:, :, 2]), np.repeat([[-0.4], [-0.1], [0.2]], 16, axis=1), atol=1e-12)
    azimuth = np.mod(np.arctan2(dirs[1, :, 1], dirs[1, :, 0]), 2 * np.pi)
    np.testing.assert_allclose(azimuth, 2 * np.pi * np.arange(16) / 16, atol=1e-12)


def test_depth_camera_looks_along_body_x_with_rows_from_the_top_left():
    cfg = SensorConfig.load({"kind": "depth", "width": 4, "height": 2, "fov": math.pi / 2})
    dirs = camera_directions(cfg).reshape(2, 4, 3)
    assert np.all(dirs[..., 0] > 0.0)  # forward
    assert np.all(dirs[0, :, 2] > 0.0) and np.all(dirs[1, :, 2] < 0.0)  # top row looks up
    assert np.all(dirs[:, :2, 1] > 0.0) and np.all(dirs[:, 2:, 1] < 0.0)  # left columns look toward +y
    # The outermost pixel centres lie half a pixel inside the horizontal field of view.
    np.testing.assert_allclose(dirs[0, 0, 1] / dirs[0, 0, 0], math.tan(math.pi / 4) * 0.75, atol=1e-12)


# ---------------------------------------------------------------------------------------------- exact geometry
@pytest.mark.parametrize("caster", ["pybullet", "exact"])
def test_lidar_reads_the_walls_of_an_empty_room(caster):
    env = _env("lidar", room=EMPTY, caster=caster, max_range=10.0, **CLEAN)
    _, info = env.reset(seed=0, options={"position": [1.3, 3.1, 0.9]})
    s = info["sensor"]
    want = _box_room_ranges(s["origin"], s["directions"], EMPTY["size"], [], 10.0)
    np.testing.assert_allclose(s["ranges"], want, rtol=0, atol=1e-9)
    env.close()


@pytest.mark.parametrize("caster", ["pybullet", "exact"])
def test_lidar_reads_a_box(caster):
    env = _env("lidar", room=ONE_BOX, caster=caster, beams=256, rows=16, max_range=10.0, **CLEAN)
    _, info = env.reset(seed=0, options={"position": [1.5, 2.0, 1.2]})
    s = info["sensor"]
    half = np.array(BOX["half_extents"])
    want = _box_room_ranges(s["origin"], s["directions"], ONE_BOX["size"], [(BOX["center"], half)], 10.0)
    hits = s["origin"] + want[:, None] * s["directions"]
    # Distance of each reference hit point from the nearest box edge: Bullet rounds edges by its 0.04 m margin.
    rel = np.abs(hits - BOX["center"]) - half
    on_box = np.all(rel <= 1e-9, axis=1)
    edge_gap = np.sort(-rel, axis=1)[:, 1]  # second-smallest gap to a face plane = distance to an edge
    assert on_box.sum() > 100  # the box fills part of the view
    away = ~on_box | (edge_gap > 0.05)
    np.testing.assert_allclose(s["ranges"][away], want[away], rtol=0, atol=1e-9)
    if caster == "exact":
        np.testing.assert_allclose(s["ranges"], want, rtol=0, atol=1e-9)
    env.close()


def test_lidar_larger_than_one_ray_batch_is_cast_in_chunks():
    env = _env("lidar", room=ONE_BOX, beams=4096, rows=5, max_range=10.0, **CLEAN)
    _, info = env.reset(seed=0, options={"position": [1.5, 2.0, 1.2]})
    s = info["sensor"]
    assert s["ranges"].shape[0] > 16384
    exact = _env("lidar", room=ONE_BOX, beams=4096, rows=5, max_range=10.0, caster="exact", **CLEAN)
    _, ref = exact.reset(seed=0, options={"position": [1.5, 2.0, 1.2]})
    close = np.abs(s["ranges"] - ref["sensor"]["ranges"]) < 1e-9
    assert close[-4096:].mean() > 0.95 and close.mean() > 0.95  # the last chunk was cast as well
    env.close()
    exact.close()


def test_depth_camera_facing_a_wall_reads_its_distance():
    env = _env("depth", room=EMPTY, max_range=6.0, width=33, height=25, **CLEAN)
    _, info = env.reset(seed=0, options={"position": [1.5, 2.5, 1.5]})
    s = info["sensor"]
    centre = 12 * 33 + 16
    np.testing.assert_allclose(s["directions"][centre], [1.0, 0.0, 0.0], atol=1e-12)
    assert abs(s["ranges"][centre] - 4.5) <= _depth_tolerance(np.array(4.5), 6.0)
    want = _box_room_ranges(s["origin"], s["directions"], EMPTY["size"], [], 6.0)
    assert np.all(np.abs(s["ranges"] - want) <= _depth_tolerance(want, 6.0))
    env.close()


def test_depth_camera_sees_a_box_and_the_walls_normally_hidden_from_the_render_camera():
    env = _env("depth", room=ONE_BOX, max_range=8.0, width=40, height=30, **CLEAN)
    for position, yaw_target in (([1.5, 2.0, 1.2], "box ahead"), ([5.0, 4.0, 2.5], "corner")):
        _, info = env.reset(seed=0, options={"position": position})
        s = info["sensor"]
        boxes = [(BOX["center"], np.array(BOX["half_extents"]))]
        want = _box_room_ranges(s["origin"], s["directions"], ONE_BOX["size"], boxes, 8.0)
        off = np.abs(s["ranges"] - want) > _depth_tolerance(want, 8.0)
        assert off.mean() <= 0.01, yaw_target  # at most a silhouette pixel here and there
    env.close()


def test_depth_camera_turns_with_the_body():
    # Mid-flight the body rolls and pitches: the rendered ranges still equal exact casts along the given rays.
    env = _env("depth", scenario="default", rate_hz=50.0, **CLEAN)
    exact = _env("depth", scenario="default", rate_hz=50.0, caster="exact", **CLEAN)
    _, infos = _fly(env, 40, seed=4)
    _, ref = _fly(exact, 40, seed=4)
    tilted = 0
    for a, b in zip(infos, ref, strict=True):
        np.testing.assert_array_equal(a["sensor"]["directions"], b["sensor"]["directions"])
        tilted += np.linalg.norm(a["true_state"][6:8]) > 0.05
        want = b["sensor"]["ranges"]
        off = np.abs(a["sensor"]["ranges"] - want) > _depth_tolerance(want, 5.0)
        assert off.mean() <= 0.01
    assert tilted > 5
    forward = infos[-1]["sensor"]["directions"].reshape(24, 32, 3)[11:13, 15:17].mean(axis=(0, 1))
    assert abs(forward[2]) > 1e-3 or abs(forward[1]) > 1e-3  # not the level, yaw-0 camera any more
    env.close()
    exact.close()


@pytest.mark.parametrize("kind", KINDS)
def test_no_return_within_range_reads_max_range(kind):
    env = _env(kind, room={"size": [20.0, 20.0, 20.0], "obstacles": []}, max_range=0.5, **CLEAN)
    _, info = env.reset(seed=0, options={"position": [10.0, 10.0, 10.0]})
    np.testing.assert_array_equal(info["sensor"]["ranges"], 0.5)
    env.close()


# ---------------------------------------------------------------------------------------------- noise, dropout
@pytest.mark.parametrize("kind", KINDS)
def test_share_of_nan_rays_is_the_dropout(kind):
    env = _env(kind, rate_hz=50.0, dropout=0.2, noise_std=0.0)
    _, infos = _fly(env, 20, seed=1)
    ranges = np.concatenate([info["sensor"]["ranges"] for info in infos])
    sigma = math.sqrt(0.2 * 0.8 / ranges.size)
    assert abs(np.isnan(ranges).mean() - 0.2) < 4 * sigma
    env.close()


@pytest.mark.parametrize("kind", KINDS)
def test_range_noise_has_the_configured_std(kind):
    noisy = _env(kind, room=ONE_BOX, rate_hz=50.0, noise_std=0.05, dropout=0.0, max_range=10.0)
    clean = _env(kind, room=ONE_BOX, rate_hz=50.0, noise_std=0.0, dropout=0.0, max_range=10.0)
    _, a = _fly(noisy, 15, seed=2, options={"position": [1.5, 2.0, 1.2]})
    _, b = _fly(clean, 15, seed=2, options={"position": [1.5, 2.0, 1.2]})
    errors = np.concatenate([x["sensor"]["ranges"] - y["sensor"]["ranges"] for x, y in zip(a, b, strict=True)])
    assert errors.size > 2000
    assert abs(errors.std() - 0.05) < 0.05 * 0.1 and abs(errors.mean()) < 0.005
    noisy.close()
    clean.close()


# ---------------------------------------------------------------------------------------------- rate
@pytest.mark.parametrize("rate_hz, every", [(10.0, 5), (50.0, 1), (7.0, 7), (0.5, 100)])
def test_frames_come_every_round_50_over_rate_steps(rate_hz, every):
    env = _env("lidar", scenario="paper_boundary", rate_hz=rate_hz)
    _, infos = _fly(env, 120, seed=0, options={"position": [3.0, 2.5, 1.5], "goal": [5.0, 4.0, 2.5]})
    assert len(infos) == 121
    for step, info in enumerate(infos):
        s = info["sensor"]
        assert s["fresh"] == (step % every == 0), step
        assert s["time"] == pytest.approx((step - step % every) * 0.02)
        if not s["fresh"]:  # the last frame, repeated (as read-only copies, so kept infos never alias)
            np.testing.assert_array_equal(s["ranges"], infos[step - 1]["sensor"]["ranges"])
            np.testing.assert_array_equal(s["origin"], infos[step - 1]["sensor"]["origin"])
    env.close()


# ---------------------------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_same_readings_other_seed_other_dropouts(kind):
    runs = []
    for seed in (5, 5, 6):
        env = _env(kind, rate_hz=50.0, dropout=0.1)
        _, infos = _fly(env, 10, seed=seed)
        runs.append([info["sensor"]["ranges"] for info in infos])
        env.close()
    for a, b in zip(runs[0], runs[1], strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(np.isnan(a), np.isnan(b)) for a, b in zip(runs[0], runs[2], strict=False))


@pytest.mark.parametrize("sensor", ["lidar", "depth", {"kind": "lidar", "caster": "exact", "dropout": 0.3}])
@pytest.mark.parametrize("scenario", ["default", "cluttered"])
def test_a_sensor_changes_neither_the_room_nor_the_physics(sensor, scenario):
    plain = ACARoomEnv(scenario)
    sensed = ACARoomEnv(scenario, sensor=sensor)
    for seed in (0, 1):
        obs_a, info_a = _fly(plain, 60, seed=seed)
        obs_b, info_b = _fly(sensed, 60, seed=seed)
        assert plain.unwrapped.room == sensed.unwrapped.room
        np.testing.assert_array_equal(plain.unwrapped.goal, sensed.unwrapped.goal)
        assert len(obs_a) == len(obs_b)
        for a, b in zip(obs_a, obs_b, strict=True):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(info_a, info_b, strict=True):
            np.testing.assert_array_equal(a["true_state"], b["true_state"])
            assert a["clearance"] == b["clearance"]
            assert "sensor" not in a and "sensor" in b
    plain.close()
    sensed.close()


def test_without_a_sensor_the_env_has_none():
    env = ACARoomEnv("default")
    obs, info = env.reset(seed=0)
    assert env.sensor_config is None and "sensor" not in info
    assert obs.shape == (41,) and env.observation_space.shape == (41,)
    env.close()


# ---------------------------------------------------------------------------------------------- observation
@pytest.mark.parametrize("kind", KINDS)
def test_observation_sensor_appends_the_ranges(kind):
    env = ACARoomEnv("default", sensor={"kind": kind, "dropout": 0.2}, observation_sensor=True)
    n = env.sensor_config.rays
    assert env.observation_space.shape == (41 + n,)
    np.testing.assert_array_equal(env.observation_space.high[41:], env.sensor_config.max_range)
    observations, infos = _fly(env, 8, seed=3)
    plain = ACARoomEnv("default")
    base, _ = _fly(plain, 8, seed=3)
    for obs, info, ref in zip(observations, infos, base, strict=True):
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        np.testing.assert_array_equal(obs[:41], ref)
        ranges = info["sensor"]["ranges"]
        assert np.isnan(ranges).any()
        want = np.where(np.isnan(ranges), env.sensor_config.max_range, ranges).astype(np.float32)
        np.testing.assert_array_equal(obs[41:], want)
    env.close()
    plain.close()


# ---------------------------------------------------------------------------------------------- configs
def test_a_string_picks_the_bundled_default_and_a_mapping_starts_from_it():
    assert SensorConfig.load("lidar") == SensorConfig.load("lidar").replace()
    depth = SensorConfig.load({"kind": "depth", "width": 8})
    assert depth.width == 8 and depth.height == SensorConfig.load("depth").height
    env = gym.make("ACARoom-v0", sensor="depth")
    assert env.unwrapped.sensor_config == SensorConfig.load("depth")
    env.close()


def test_sensor_blocks_of_scenario_and_vehicle_and_their_precedence():
    scenario = ScenarioConfig.load("default").replace(sensor={"kind": "lidar", "beams": 12})
    vehicle = VehicleConfig.load("ardrone2").replace(sensor="depth")
    assert ACARoomEnv(scenario).sensor_config.beams == 12
    assert ACARoomEnv("default", vehicle=vehicle).sensor_config.kind == "depth"
    assert ACARoomEnv(scenario, vehicle=vehicle).sensor_config.kind == "lidar"  # the scenario's first
    assert ACARoomEnv(scenario, vehicle=vehicle, sensor="depth").sensor_config.kind == "depth"  # the argument's


@pytest.mark.parametrize(
    "sensor, words",
    [
        ("sonar", ["sonar", "depth, lidar"]),
        ({"kind": "radar"}, ["kind", "radar"]),
        ({"beams": 8}, ["kind", "required"]),
        ({"kind": "lidar", "beems": 8}, ["beems", "known keys"]),
        ({"kind": "depth", "beams": 8}, ["beams", "lidar"]),
        ({"kind": "lidar", "rate_hz": 0.0}, ["rate_hz", "Hz"]),
        ({"kind": "lidar", "rate_hz": 60.0}, ["rate_hz", "50"]),
        ({"kind": "lidar", "max_range": -1.0}, ["max_range", "m"]),
        ({"kind": "lidar", "noise_std": 2.0}, ["noise_std", "m"]),
        ({"kind": "lidar", "dropout": 1.0}, ["dropout", "[0, 1)"]),
        ({"kind": "lidar", "elevation": [0.5, -0.5]}, ["elevation"]),
        ({"kind": "lidar", "elevation": [0.0, 2.0]}, ["elevation", "rad"]),
        ({"kind": "depth", "fov": 3.5}, ["fov", "rad"]),
        ({"kind": "depth", "width": 0}, ["width", "px"]),
        ({"kind": "lidar", "caster": "gpu"}, ["caster", "exact"]),
    ],
)
def test_bad_sensor_input_is_named(sensor, words):
    with pytest.raises(ValueError) as err:
        ACARoomEnv("default", sensor=sensor)
    for word in words:
        assert word in str(err.value), (word, str(err.value))


def test_bad_observation_sensor_is_named():
    with pytest.raises(ValueError, match="observation_sensor"):
        ACARoomEnv("default", observation_sensor=True)
    with pytest.raises(TypeError, match="observation_sensor"):
        ACARoomEnv("default", sensor="lidar", observation_sensor="yes")
    with pytest.raises(TypeError, match="sensor"):
        ScenarioConfig.load("default").replace(sensor=3)


# ---------------------------------------------------------------------------------------------- pickling
@pytest.mark.parametrize("kind", KINDS)
def test_pickled_env_keeps_its_sensor(kind):
    env = ACARoomEnv("default", sensor={"kind": kind, "dropout": 0.1}, observation_sensor=True)
    assert {"kind": kind, "dropout": 0.1} in env._ezpickle_args
    copy = pickle.loads(pickle.dumps(env))
    assert copy.sensor_config == env.sensor_config and copy.observation_sensor
    obs_a, info_a = env.reset(seed=9)
    obs_b, info_b = copy.reset(seed=9)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(info_a["sensor"]["ranges"], info_b["sensor"]["ranges"])
    env.close()
    copy.close()


def test_consecutive_infos_share_no_sensor_array():
    """Between frames the reading repeats, but as fresh arrays: kept infos do not alias each other."""
    env = gym.make("ACARoom-v0", sensor="lidar").unwrapped
    _, first = env.reset(seed=0)
    _, _, _, _, second = env.step(np.zeros(3, dtype=np.float32))
    assert not second["sensor"]["fresh"]
    for key in ("origin", "directions", "ranges"):
        assert not np.shares_memory(first["sensor"][key], second["sensor"][key])
        np.testing.assert_array_equal(first["sensor"][key], second["sensor"][key])
    env.close()
