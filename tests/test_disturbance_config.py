"""DisturbanceConfig: defaults off, shorthand forms of state_noise, every bad value named; the scenario block."""

import numpy as np
import pytest
import yaml

from aca_gym.disturbances import STATE_NOISE_GROUPS, DisturbanceConfig
from aca_gym.scenario import ScenarioConfig


def test_defaults_are_off_and_load_of_empty_or_none_gives_them():
    for source in (None, {}, DisturbanceConfig()):
        cfg = DisturbanceConfig.load(source)
        assert cfg == DisturbanceConfig() and not cfg.active
    cfg = DisturbanceConfig()
    assert cfg.wind == (0.0, 0.0, 0.0) and cfg.state_noise == (0.0,) * 4 and cfg.latency_steps == 0
    assert (cfg.mass_scale, cfg.drag_scale, cfg.thrust_scale, cfg.motor_failure) == (1.0, 1.0, 1.0, 0.0)


@pytest.mark.parametrize(
    "change",
    [
        {"wind": [0.0, 0.3, 0.0]},
        {"gust": 0.2},
        {"latency_steps": 1},
        {"state_noise": 0.01},
        {"state_noise": {"rate": 0.05}},
        {"mass_scale": 1.15},
        {"drag_scale": 0.75},
        {"thrust_scale": 0.9},
        {"motor_failure": 0.3},
    ],
)
def test_each_fault_alone_makes_it_active(change):
    assert DisturbanceConfig.load(change).active


def test_settings_that_change_nothing_are_not_active():
    assert not DisturbanceConfig.load({"gust_period": 3.0, "failed_rotor": 2, "wind": [0, 0, 0]}).active


def test_state_noise_accepts_a_number_a_mapping_or_four_numbers():
    assert DisturbanceConfig.load({"state_noise": 0.02}).state_noise == (0.02,) * 4
    assert DisturbanceConfig.load({"state_noise": 1}).state_noise == (1.0,) * 4
    partial = DisturbanceConfig.load({"state_noise": {"position": 0.01, "velocity": 0.02}})
    assert partial.state_noise == (0.01, 0.02, 0.0, 0.0)
    full = DisturbanceConfig.load({"state_noise": [0.01, 0.02, 0.003, 0.04]})
    assert full.state_noise == (0.01, 0.02, 0.003, 0.04)
    np.testing.assert_array_equal(full.state_noise_std, np.repeat([0.01, 0.02, 0.003, 0.04], 3))
    assert full.state_noise_std.shape == (12,)
    # Direct construction takes the same shorthand, and the canonical form round-trips.
    assert DisturbanceConfig(state_noise=0.5).state_noise == (0.5,) * 4
    assert DisturbanceConfig.load(full.to_dict()) == full
    assert STATE_NOISE_GROUPS == ("position", "velocity", "attitude", "rate")


def test_integral_floats_become_ints_and_ints_become_floats():
    cfg = DisturbanceConfig.load({"latency_steps": 2.0, "failed_rotor": 3.0, "gust": 1})
    assert cfg.latency_steps == 2 and isinstance(cfg.latency_steps, int)
    assert cfg.failed_rotor == 3 and isinstance(cfg.gust, float)


@pytest.mark.parametrize(
    "change, error, message",
    [
        ({"wnd": [1, 0, 0]}, ValueError, r"unknown key 'wnd'"),
        ({"wind": [1, 0]}, ValueError, r"DisturbanceConfig.wind must have 3 elements"),
        ({"wind": [1e3, 0, 0]}, ValueError, r"DisturbanceConfig.wind = .* N: every element must lie in \[-50, 50\]"),
        ({"wind": [float("nan"), 0, 0]}, ValueError, r"DisturbanceConfig.wind must be finite"),
        ({"wind": "east"}, TypeError, r"DisturbanceConfig.wind must be a list"),
        ({"gust": -0.1}, ValueError, r"DisturbanceConfig.gust = -0.1 N is out of range \[0, 50\]"),
        ({"gust_period": 0.0}, ValueError, r"DisturbanceConfig.gust_period = 0 s is out of range \[0.02, 60\]"),
        ({"latency_steps": -1}, ValueError, r"DisturbanceConfig.latency_steps = -1 steps is out of range \[0, 50\]"),
        ({"latency_steps": 1.5}, TypeError, r"DisturbanceConfig.latency_steps must be an integer"),
        ({"state_noise": -0.01}, ValueError, r"DisturbanceConfig.state_noise = .*every element must lie in \[0, 10\]"),
        (
            {"state_noise": {"pos": 0.01}},
            ValueError,
            r"DisturbanceConfig.state_noise: unknown key 'pos'; known keys: "
            r"position, velocity, attitude, rate",
        ),
        ({"state_noise": [0.1, 0.1, 0.1]}, ValueError, r"DisturbanceConfig.state_noise must have 4 elements"),
        ({"state_noise": True}, TypeError, r"DisturbanceConfig.state_noise must be a number"),
        ({"state_noise": {"rate": "lots"}}, TypeError, r"DisturbanceConfig.state_noise\[3\] must be a number"),
        ({"mass_scale": 0.0}, ValueError, r"DisturbanceConfig.mass_scale = 0 is out of range \(0, 10\]"),
        ({"drag_scale": -1.0}, ValueError, r"DisturbanceConfig.drag_scale"),
        ({"thrust_scale": 11.0}, ValueError, r"DisturbanceConfig.thrust_scale = 11 is out of range"),
        ({"motor_failure": 1.5}, ValueError, r"DisturbanceConfig.motor_failure = 1.5 is out of range \[0, 1\]"),
        ({"failed_rotor": 4}, ValueError, r"DisturbanceConfig.failed_rotor = 4 must be one of 0, 1, 2, 3"),
        ({"failed_rotor": True}, TypeError, r"DisturbanceConfig.failed_rotor must be an integer"),
    ],
)
def test_bad_values_name_the_field(change, error, message):
    with pytest.raises(error, match=message):
        DisturbanceConfig.load(change)


def test_scenarios_carry_a_disturbances_block_default_off(tmp_path):
    plain = ScenarioConfig.load("default")
    assert plain.disturbances == DisturbanceConfig() and not plain.disturbances.active
    data = {**plain.to_dict(), "disturbances": {"latency_steps": 1, "state_noise": {"position": 0.01}}}
    path = tmp_path / "faulty.yaml"
    path.write_text(yaml.safe_dump(data))
    faulty = ScenarioConfig.load(path)
    assert faulty.disturbances.latency_steps == 1 and faulty.disturbances.state_noise == (0.01, 0.0, 0.0, 0.0)
    assert faulty.room == plain.room and faulty.disturbances.active
    # A scenario YAML without the block (every bundled one) loads unchanged.
    assert ScenarioConfig.load({k: v for k, v in plain.to_dict().items() if k != "disturbances"}) == plain
    # An empty block (``disturbances:`` with nothing under it reads as null) means none.
    empty = tmp_path / "empty.yaml"
    empty.write_text("description: x\ndisturbances:\n")
    assert ScenarioConfig.load(empty).disturbances == DisturbanceConfig()


def test_a_bad_key_in_the_scenario_block_is_named():
    with pytest.raises(ValueError, match=r"ScenarioConfig.disturbances: unknown key 'latency'"):
        ScenarioConfig.load({"disturbances": {"latency": 1}})
    with pytest.raises(TypeError, match=r"ScenarioConfig.disturbances must be a mapping"):
        ScenarioConfig.load({"disturbances": 3})
