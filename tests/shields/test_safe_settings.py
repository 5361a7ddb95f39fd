"""A setting the default method accepts is one measured safe; any other is refused with the range."""

import gymnasium as gym
import pytest

import aca_gym  # noqa: F401
from aca_gym.shields import ACAShield
from aca_gym.shields.config import ShieldConfig, bundled_model
from aca_gym.shields.safe_settings import SAFE_MARGIN, SAFE_TAU, check_settings, is_guaranteed, least_tau


@pytest.mark.parametrize("vehicle", ["ardrone2", "crazyflie"])
@pytest.mark.parametrize(
    "field, value, says",
    [
        ("tau", 0.5, r"tau = 0.5 s lies outside \[1.25, 5\] s"),
        ("tau", 1.0, r"tau = 1 s lies outside \[1.25, 5\] s"),
        ("tau", 1.24, r"outside \[1.25, 5\] s"),
        ("tau", 6.0, r"tau = 6 s lies outside \[1.25, 5\] s"),
        ("margin", 0.0, r"margin = 0 m lies outside \[0.05, 0.3\] m"),
        ("margin", 0.5, r"margin = 0.5 m lies outside \[0.05, 0.3\] m"),
        ("margin", 0.02, r"margin = 0.02 m lies outside"),
    ],
)
def test_the_default_method_refuses_what_it_cannot_keep_safe(vehicle, field, value, says):
    with pytest.raises(ValueError, match=says):
        ACAShield(gym.make("ACARoom-v0", vehicle=vehicle), **{field: value})


@pytest.mark.parametrize("vehicle", ["ardrone2", "crazyflie"])
def test_the_ends_of_the_safe_ranges_are_accepted(vehicle):
    for tau in SAFE_TAU:
        assert ACAShield(gym.make("ACARoom-v0", vehicle=vehicle), tau=tau).config.tau == tau
    for margin in SAFE_MARGIN:
        assert ACAShield(gym.make("ACARoom-v0", vehicle=vehicle), margin=margin).config.margin == margin


def test_the_paper_and_the_baselines_keep_their_own_rules():
    env = gym.make("ACARoom-v0")
    assert ACAShield(env, config="paper", tau=0.3).config.tau == 0.3  # Fig. 4's sweep: any tau
    assert ACAShield(env, config="paper", margin=0.0).config.margin == 0.0
    with pytest.raises(ValueError, match=r"tau = 0.2 s lies outside \[0.31, 10\] s.*cbf method"):
        ACAShield(env, config="cbf", tau=0.2)  # below 2 half-rise times of the AR.Drone's tilt (0.15 s)


def test_the_least_tau_follows_the_slower_of_the_two_rules():
    model = bundled_model("ardrone2")
    default = ShieldConfig.load("default")
    assert is_guaranteed(default) and not is_guaranteed(ShieldConfig.load("paper"))
    assert least_tau(default, model) == SAFE_TAU[0]
    slow = default.replace(horizon_per_half_rise=10.0)
    slower = default.replace(horizon_per_half_rise=10.0, tau=1.5)  # 10 x 0.15 s = 1.5 s
    assert least_tau(slow, model) == pytest.approx(1.5, abs=0.02)
    with pytest.raises(ValueError, match="tau = 1.25 s lies outside"):
        check_settings(slow, model)
    check_settings(slower.replace(tau=1.55), model)
    sluggish = model.replace(k_p2=4.0, k_d=4.0)  # a tilt that takes about 0.6 s to rise halfway
    with pytest.raises(ValueError, match="horizon_per_half_rise = 10 .* beyond the accepted range"):
        check_settings(slow.replace(tau=5.0), sluggish)


def test_a_room_too_small_for_the_grown_vehicle_is_an_error_naming_the_margin():
    env = ACAShield(gym.make("ACARoom-v0", room={"size": [3.0, 3.0, 0.85]}), margin=0.15)
    with pytest.raises(ValueError, match=r"robot_radius 0.3 m, margin 0.15 m.*room of size"):
        env.reset(seed=0, options={"position": [0.5, 1.5, 0.425], "goal": [2.5, 1.5, 0.425]})


@pytest.mark.parametrize("field, value", [("disturbance_observer", False), ("observer_axes", "z")])
def test_an_ablation_of_the_observer_is_flown_with_a_warning_that_it_carries_no_guarantee(field, value):
    with pytest.warns(UserWarning, match=f"{field} = {value!r} leaves the default method.*no setting"):
        shield = ACAShield(gym.make("ACARoom-v0"), **{field: value})
    assert not is_guaranteed(shield.config) and is_guaranteed(ShieldConfig.load("default"))
