"""The disturbance observer's thrust-scale model (``observer_model: scale``, shields/observer.py)."""

from __future__ import annotations

import numpy as np
import pytest

from aca_gym.shield_config import ShieldConfig, bundled_model
from aca_gym.shields.model import derivative, model_coefficients, rollout_states, with_bias
from aca_gym.shields.observer import SCALE_RANGE, DisturbanceObserver

PERIOD = 0.02


def observed(
    truth_estimate,
    model: str,
    axes=(1.0, 1.0, 1.0),
    cycles: int = 300,
    noise: float = 0.0,
    seed: int = 0,
    scale_prior: float = 0.0,
    uncertainty: list | None = None,
):
    """Estimates (cycles, 3 or 4) of an observer fed the states that the model with ``truth_estimate`` (the
    (3,) or (4,) argument of with_bias) flies under a varying command (hover, climbs, tilts up to 0.3 rad),
    with Gaussian noise of ``noise`` (m/s) on the velocities it sees; each cycle's scale uncertainty is appended
    to ``uncertainty`` (a list) if one is given."""
    coef = model_coefficients(bundled_model("crazyflie", "tilt-compensated"))
    observer = DisturbanceObserver(
        coef, PERIOD, 0.3, 0.02, np.asarray(axes, dtype=np.float64), model=model, scale_prior=scale_prior
    )
    truth = with_bias(coef, np.asarray(truth_estimate, dtype=np.float64))
    rng = np.random.default_rng(seed)
    state = np.zeros(12)
    state[2] = 1.5
    out = []
    for k in range(cycles):
        seen = state.copy()
        if noise:
            seen[3:6] += rng.normal(0.0, noise, 3)
        out.append(observer.update(seen).copy())
        if uncertainty is not None:
            uncertainty.append(observer.scale_uncertainty)
        command = np.array([0.5 * np.sin(0.05 * k), 0.3 * np.sin(0.03 * k), 0.3 * np.cos(0.04 * k)])
        observer.applied(seen, command)
        state = rollout_states(state, command, truth, PERIOD, 1)[-1]
    return np.array(out)


def test_scale_model_finds_a_thrust_scale_and_a_horizontal_bias_and_starts_at_one():
    """A vehicle 15 % heavier (s = 1/1.15) in a steady horizontal wind: s and (d_x, d_y) converge (time
    constant 0.3 s), d_z stays 0; the estimate starts at (0, 0, 0, 1)."""
    truth = [0.3, -0.2, 0.0, 1.0 / 1.15]
    est = observed(truth, "scale")
    assert np.array_equal(est[0], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(est[-1], truth, atol=1e-3)
    assert np.all(est[:, 2] == 0.0)


def test_scale_model_takes_a_pure_scale_error_as_no_horizontal_bias_under_tilt():
    """A scale error under tilts up to 0.3 rad leaves no horizontal part: the oblique split along the thrust
    acceleration attributes the tilted residual to s, not to a horizontal bias (an orthogonal projection
    on the thrust would not)."""
    est = observed([0.0, 0.0, 0.0, 0.8], "scale")
    assert np.abs(est[:, :2]).max() < 5e-3
    assert est[-1, 3] == pytest.approx(0.8, abs=1e-3)


def test_scale_model_takes_a_horizontal_force_as_no_scale_error():
    """A horizontal bias alone changes nothing along z: s stays 1 within the low-pass error."""
    est = observed([0.5, 0.4, 0.0], "scale")
    assert np.abs(est[:, 3] - 1.0).max() < 1e-3
    np.testing.assert_allclose(est[-1, :2], [0.5, 0.4], atol=1e-3)


def test_scale_model_matches_a_vertical_bias_at_hover_by_a_scale():
    """A vertical bias is not estimated: at hover it is read as a scale (below 1 for a downward bias) with
    which the model predicts the vehicle's vertical acceleration where it settles (here a steady sink)."""
    coef = model_coefficients(bundled_model("crazyflie", "tilt-compensated"))
    observer = DisturbanceObserver(coef, PERIOD, 0.3, 0.02, np.ones(3), model="scale")
    truth = with_bias(coef, np.array([0.0, 0.0, -1.2]))
    state = np.zeros(12)
    for _ in range(400):
        observer.update(state)
        observer.applied(state, np.zeros(3))
        state = rollout_states(state, np.zeros(3), truth, PERIOD, 1)[-1]
    true_acc, predicted_acc = np.empty(12), np.empty(12)
    derivative(state, np.zeros(3), truth, true_acc)
    derivative(state, np.zeros(3), with_bias(coef, observer.bias), predicted_acc)
    assert state[5] < -0.2 and observer.bias[2] == 0.0 and observer.bias[3] < 0.95
    np.testing.assert_allclose(predicted_acc[3:6], true_acc[3:6], atol=1e-3)


def test_scale_model_with_axes_z_estimates_only_the_scale():
    """``observer_axes: z`` with the scale model: the thrust scale only, the horizontal bias held at 0."""
    est = observed([0.3, -0.2, 0.0, 0.9], "scale", axes=(0.0, 0.0, 1.0))
    assert np.all(est[:, :3] == 0.0)
    assert est[-1, 3] == pytest.approx(0.9, abs=5e-3)


def test_scale_estimate_is_robust_to_the_mild_velocity_noise():
    """2 cm/s of velocity noise (the mild fault set): after its settling time s stays within 0.05 of the
    truth (a 15 % mass error is 0.13) and the horizontal bias within 0.5 m/s^2."""
    truth = np.array([0.0, 0.0, 0.0, 1.0 / 1.15])
    est = observed(truth, "scale", cycles=600, noise=0.02)[100:]
    assert np.abs(est[:, 3] - truth[3]).max() < 0.05
    assert np.abs(est[:, :2]).max() < 0.5


def test_scale_estimate_is_bounded():
    """A thrust error beyond a factor of 2 is held at the bound (SCALE_RANGE)."""
    est = observed([0.0, 0.0, 0.0, 0.3], "scale", cycles=400)
    assert est[:, 3].min() == SCALE_RANGE[0]
    assert np.all((est[:, 3] >= SCALE_RANGE[0]) & (est[:, 3] <= SCALE_RANGE[1]))


def test_bias_model_is_unchanged_by_the_scale_option():
    """``model="bias"`` (3,) estimates as before: a (4,) truth with s = 1 is the (3,) bias."""
    a = observed([0.3, -0.2, -1.3], "bias", cycles=100)
    b = observed([0.3, -0.2, -1.3, 1.0], "bias", cycles=100)
    assert a.shape == (100, 3)
    np.testing.assert_array_equal(a, b)


def test_bad_observer_model_and_bias_shape_are_value_errors():
    coef = model_coefficients(bundled_model("crazyflie", "tilt-compensated"))
    with pytest.raises(ValueError, match="model"):
        DisturbanceObserver(coef, PERIOD, 0.3, 0.02, np.ones(3), model="gain")
    with pytest.raises(ValueError, match="bias"):
        with_bias(coef, np.zeros(2))
    with pytest.raises(ValueError, match="observer_model"):
        ShieldConfig.load(None).replace(observer_model="gain")
    assert ShieldConfig.load("paper").disturbance_observer is False


def _reference_step(observer: DisturbanceObserver, state: np.ndarray) -> np.ndarray:
    """The module docstring's update written out in NumPy: what the compiled :func:`observe` must equal."""
    from aca_gym.shields.model import thrust_acceleration
    from aca_gym.shields.observer import MIN_VERTICAL_THRUST

    bias = observer.bias.copy()
    previous, command = observer._last
    end = rollout_states(previous, command, with_bias(observer.coef, bias), observer.dt, observer.n_steps)[-1]
    residual = (state[3:6] - end[3:6]) / observer.period
    if observer.model == "bias":
        return bias + observer.gain * observer.axes * residual
    q = 0.5 * (
        np.array(thrust_acceleration(previous, command, observer.coef))
        + thrust_acceleration(end, command, observer.coef)
    )
    delta_s = residual[2] / q[2] if q[2] >= MIN_VERTICAL_THRUST and observer.axes[2] else 0.0
    bias[:2] += observer.gain * observer.axes[:2] * (residual[:2] - delta_s * q[:2])
    bias[3] = min(max(bias[3] + observer.gain * delta_s, SCALE_RANGE[0]), SCALE_RANGE[1])
    return bias


@pytest.mark.parametrize("model", ["bias", "scale"])
@pytest.mark.parametrize("axes", [(1.0, 1.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 1.0)])
def test_the_compiled_step_equals_the_formula_bit_for_bit(model, axes):
    """300 cycles of random states and commands (tilts to 0.4 rad, velocities to 4 m/s): each compiled update
    equals the NumPy formula exactly, so compiling it changed no decision."""
    coef = model_coefficients(bundled_model("ardrone2", "tilt-compensated"))
    observer = DisturbanceObserver(coef, PERIOD, 0.3, 0.02, np.asarray(axes, dtype=np.float64), model=model)
    rng = np.random.default_rng(11)
    state = np.zeros(12)
    state[2] = 1.0
    observer.update(state)
    for _ in range(300):
        observer.applied(state, rng.uniform([-1.0, -0.4, -0.4], [1.0, 0.4, 0.4]))
        state = np.concatenate(
            [rng.uniform(0, 3, 3), rng.uniform(-4, 4, 3), rng.uniform(-0.4, 0.4, 3), rng.uniform(-2, 2, 3)]
        )
        expected = _reference_step(observer, state)
        assert np.array_equal(observer.update(state), expected)
    assert np.any(observer.bias[:2] != 0.0) or not any(axes[:2])


@pytest.mark.parametrize("scale", [1 / 1.15, 1 / 0.85, 0.81, 1.19])
def test_scale_uncertainty_bounds_the_error_left_from_the_reset(scale):
    """Class (q): the uncertainty starts at the prior (0.2), shrinks by the factor 1 - K eta per observed cycle, and
    bounds the estimate's error in every cycle for a true scale within the prior (no noise, no latency); after
    the 300 cycles it is below 1e-8."""
    widths: list[float] = []
    estimates = observed([0.0, 0.0, 0.0, scale], "scale", scale_prior=0.2, uncertainty=widths)
    gain = PERIOD / (0.3 + PERIOD)
    assert widths[0] == 0.2  # nothing observed before the first state
    assert 0.2 * (1 - gain) < widths[1] < 0.2 * (1 - 0.9 * gain)  # eta a little below 1
    assert np.all(np.abs(estimates[:, 3] - scale) <= np.array(widths) + 1e-12)
    assert widths[-1] < 1e-8 and abs(estimates[-1, 3] - scale) < 1e-6


def test_scale_uncertainty_is_zero_without_a_scale_estimate_and_the_prior_is_checked():
    """The bias model and the scale model without the z axis estimate no scale: their uncertainty is 0 whatever
    the prior; a prior outside [0, 0.5] is a ValueError that names it."""
    coef = model_coefficients(bundled_model("crazyflie", "tilt-compensated"))
    xy = np.array([1.0, 1.0, 0.0])
    for axes, model in ((np.ones(3), "bias"), (xy, "scale")):
        observer = DisturbanceObserver(coef, PERIOD, 0.3, 0.02, axes, model=model, scale_prior=0.2)
        assert observer.scale_uncertainty == 0
    for bad in (-0.1, 0.6, float("nan")):
        with pytest.raises(ValueError, match="scale_prior"):
            DisturbanceObserver(coef, PERIOD, 0.3, 0.02, np.ones(3), model="scale", scale_prior=bad)
