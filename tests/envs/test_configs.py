"""Vehicle and scenario configs: bundled files load, bad values are rejected naming field and range."""

import numpy as np
import pytest
import yaml

from aca_gym.config import available_configs
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.scenario import ScenarioConfig
from aca_gym.vehicle import VehicleConfig


def test_bundled_vehicles_and_scenarios():
    assert set(available_configs("vehicles")) >= {"ardrone2", "crazyflie"}
    assert set(available_configs("scenarios")) >= {
        "default",
        "paper_boundary",
        "paper_wall_protrusion",
        "paper_floor_protrusion",
        "paper_edge",
        "cluttered",
    }
    ardrone = VehicleConfig.load("ardrone2")
    assert ardrone.mass == pytest.approx(0.42) and ardrone.tilt_max == 0.4 and ardrone.vz_max == 1.0
    assert ardrone.substeps == 5
    crazy = VehicleConfig.load("crazyflie")
    assert crazy.mass == pytest.approx(0.027) and 0.06 <= crazy.radius <= 0.1 and crazy.substeps == 10


@pytest.mark.parametrize("name", available_configs("scenarios"))
def test_every_scenario_builds_with_both_vehicles(name):
    for vehicle in ("ardrone2", "crazyflie"):
        env = ACARoomEnv(name, vehicle=vehicle)
        _, info = env.reset(seed=0)
        assert info["clearance"] > env.scenario.spawn_margin
        env.close()


def test_paper_scenarios_have_the_described_obstacles():
    wall = ScenarioConfig.load("paper_wall_protrusion").room.obstacles[0]
    assert wall.center[0] + wall.half_extents[0] == pytest.approx(6.0)  # touches the x = 6 wall
    floor = ScenarioConfig.load("paper_floor_protrusion").room.obstacles[0]
    assert floor.center[2] == floor.half_extents[2] and floor.half_extents[1] > 4 * floor.half_extents[2]
    edge = ScenarioConfig.load("paper_edge")
    assert edge.room.obstacles[0].yaw == pytest.approx(np.pi / 4)
    assert ScenarioConfig.load("paper_boundary").room.obstacles == ()


@pytest.mark.parametrize(
    "change, message",
    [
        ({"mass": -0.1}, r"VehicleConfig.mass = -0.1 kg is out of range \(0, 100\]"),
        ({"inertia": [0.1, 0.1]}, "VehicleConfig.inertia must have 3 elements"),
        ({"physics_hz": 260}, "integer multiple of the 50 Hz"),
        ({"max_rotor_thrust": 0.5}, "max_rotor_thrust"),
        ({"radius": 0.0}, "VehicleConfig.radius"),
        ({"rotor_count": 6}, "unknown key 'rotor_count'"),
        ({"tilt_max": "big"}, "VehicleConfig.tilt_max must be a number"),
        ({"tilt_max": 1.0}, r"VehicleConfig.tilt_max = 1 rad is out of range \(0, 0.95\]"),
        # Enough for a level hover at tilt_max on one axis (the earlier check), not for a full climb at the
        # diagonal tilt (roll = pitch = tilt_max): the red team's 1.24 N and 1.4 N AR.Drones saturated there.
        ({"max_rotor_thrust": 1.24}, r"max_rotor_thrust = 1.24 N is too low.*diagonal tilt.*>= 1.59 N"),
        ({"max_rotor_thrust": 1.4}, r"max_rotor_thrust = 1.4 N is too low"),
    ],
)
def test_bad_vehicle_values_name_the_field(change, message):
    data = {**VehicleConfig.load("ardrone2").to_dict(), **change}
    with pytest.raises((ValueError, TypeError), match=message):
        VehicleConfig.from_dict(data)


def test_a_vehicle_with_thrust_for_a_full_climb_at_the_diagonal_tilt_is_accepted():
    base = VehicleConfig.load("ardrone2")
    assert base.replace(max_rotor_thrust=1.6).max_rotor_thrust == 1.6  # 6.4 N >= the 6.37 N needed
    assert base.replace(max_rotor_thrust=1.4, vz_max=0.2).vz_max == 0.2  # a gentler climb needs 5.18 N


def _scenario(tmp_path, **changes):
    data = {**ScenarioConfig.load("paper_boundary").to_dict(), **changes}
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "change, message",
    [
        ({"start_region": {"low": [1, 1, 1], "high": [7, 2, 2]}}, "start_region .* must lie inside the room"),
        ({"goal_region": {"low": [3, 1, 1], "high": [2, 2, 2]}}, r"low\[x\] = 3 m must be <= high\[x\]"),
        ({"start_region": {"low": [1, 1], "high": [2, 2, 2]}}, "RegionConfig.low must have 3 elements"),
        ({"ray_range": 0.0}, "ScenarioConfig.ray_range"),
        ({"goal_tolerance": -1.0}, "ScenarioConfig.goal_tolerance"),
        ({"sizes": [1, 2, 3]}, "unknown key 'sizes'"),
        ({"room": {"size": [6, 5, -3]}}, "RoomConfig.size"),
        ({"random_obstacles": {"count_min": 5, "count_max": 2}}, "count_min = 5 must be <= count_max"),
        ({"random_obstacles": {"half_extent_high": [3, 3, 1]}}, "too large"),
    ],
)
def test_bad_scenario_values_name_the_field(tmp_path, change, message):
    with pytest.raises((ValueError, TypeError), match=message):
        ScenarioConfig.load(_scenario(tmp_path, **change))


def test_start_region_inside_an_obstacle_is_rejected(tmp_path):
    path = _scenario(
        tmp_path,
        room={"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 1.5], "half_extents": [1, 1, 1]}]},
        start_region={"low": [2.5, 2.0, 1.0], "high": [3.5, 3.0, 2.0]},
    )
    with pytest.raises(ValueError, match="ScenarioConfig.start_region .* inside or against an obstacle"):
        ACARoomEnv(path)


def test_region_too_thin_for_the_vehicle_is_rejected(tmp_path):
    path = _scenario(tmp_path, goal_region={"low": [1, 1, 0.0], "high": [2, 2, 0.2]})
    with pytest.raises(ValueError, match="ScenarioConfig.goal_region .* clear of the walls"):
        ACARoomEnv(path)


def test_random_obstacles_lie_in_the_room_on_the_floor_on_the_size_grid():
    scenario = ScenarioConfig.load("cluttered")
    spec = scenario.random_obstacles
    rng = np.random.default_rng(0)
    counts = set()
    for _ in range(200):
        obstacles = spec.draw(scenario.room.size, rng)
        counts.add(len(obstacles))
        for ob in obstacles:
            half = np.array(ob.half_extents)
            assert np.all(half >= np.array(spec.half_extent_low) - 1e-12)
            assert np.all(half <= np.array(spec.half_extent_high) + 1e-12)
            on_grid = np.isclose(half / spec.size_step, np.round(half / spec.size_step))
            at_bound = np.isclose(half, spec.half_extent_low) | np.isclose(half, spec.half_extent_high)
            assert np.all(on_grid | at_bound)
            assert ob.center[2] == pytest.approx(ob.half_extents[2])  # standing on the floor
            corners = ob.corners()
            assert corners.min() >= -1e-9 and np.all(corners.max(axis=0) <= np.array(scenario.room.size) + 1e-9)
    assert counts == set(range(spec.count_min, spec.count_max + 1))


def test_unreachable_goal_distance_is_a_value_error(tmp_path):
    env = ACARoomEnv(_scenario(tmp_path, min_goal_distance=20.0))
    with pytest.raises(ValueError, match="min_goal_distance = 20 m"):
        env.reset(seed=0)
    env.close()
