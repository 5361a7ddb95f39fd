"""The shield's model (docs/shield.md) and its RK4 extrapolation."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from aca_gym.shield_config import ModelConfig
from aca_gym.shields.model import (
    derivative,
    horizon_steps,
    perturbed_positions,
    position_sensitivity,
    rollout_positions,
    rollout_states,
    rollout_with_sensitivity,
    thrust_acceleration,
    with_bias,
)

COEF = np.array(ModelConfig(k_drag=0.3, k_p1=3.0, k_p2=100.0, k_p3=10.0, k_d=15.0).coefficients)
#: The disturbance observer's estimates the sensitivity tests run with: none, a thrust scale s != 1 with a
#: bias (d_x, d_y, d_z, s), and the (3,) bias of the additive model.
ESTIMATES = [None, (0.3, -0.2, 0.4, 0.8), (0.3, -0.2, -1.3, 1.2), (0.3, -0.2, -1.3)]


def coefficients(compensated: bool, estimate=None) -> np.ndarray:
    """COEF, tilt-compensated or Eq. 13, with an observer estimate (see :data:`ESTIMATES`)."""
    coef = np.append(COEF, 1.0) if compensated else COEF
    return coef if estimate is None else with_bias(coef, np.array(estimate))


def _f(x, u):
    out = np.empty(12)
    derivative(np.asarray(x, dtype=np.float64), np.asarray(u, dtype=np.float64), COEF, out)
    return out


def test_hover_is_an_equilibrium_exactly():
    x = np.zeros(12)
    x[:3] = [1.0, 2.0, 1.5]
    states = rollout_states(x, np.zeros(3), COEF, 0.02, 100)
    assert np.array_equal(states[-1], x)


def test_sign_conventions_pitch_to_plus_x_roll_to_minus_y_and_gravity_restored():
    tilted_pitch = np.zeros(12)
    tilted_pitch[7] = 0.3  # rotation about +y
    acc = _f(tilted_pitch, [0.0, 0.0, 0.3])[3:6]
    assert acc[0] == pytest.approx(9.81 * np.sin(0.3)) and abs(acc[1]) < 1e-15
    assert acc[2] == pytest.approx(9.81 * (np.cos(0.3) - 1.0))  # gravity term: tilting loses lift
    tilted_roll = np.zeros(12)
    tilted_roll[6] = 0.3
    assert _f(tilted_roll, [0.0, 0.3, 0.0])[4] == pytest.approx(-9.81 * np.sin(0.3))
    # Attitude loop: k_p2 (u - r) - k_d w.
    x = np.zeros(12)
    x[9] = 0.5
    np.testing.assert_allclose(_f(x, [0.0, 0.2, -0.1])[9:12], [100 * 0.2 - 15 * 0.5, 100 * -0.1, 0.0])


def test_rotation_matrix_column_matches_rodrigues_for_large_angles():
    rng = np.random.default_rng(0)
    for i in range(40):
        r = rng.normal(size=3) * (0.2 if i % 2 else 1.0)  # both the series (< 0.7 rad) and the exact branch
        th = np.linalg.norm(r)
        K = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]]) / th
        Rm = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
        x = np.zeros(12)
        x[6:9] = r
        # With u1 = v_z = 0: v' + g e_z = g R e_z.
        np.testing.assert_allclose(_f(x, [0, 0, 0])[3:6] + [0, 0, 9.81], 9.81 * Rm[:, 2], atol=1e-12)


def test_rk4_matches_a_tight_reference_integration():
    rng = np.random.default_rng(1)
    x0 = np.concatenate([[1, 2, 1.5], rng.normal(size=3), rng.normal(size=3) * 0.2, rng.normal(size=3)])
    u = np.array([0.5, -0.3, 0.4])
    n, dt = horizon_steps(1.25, 0.02)
    path = rollout_positions(x0, u, COEF, dt, n)
    ref = solve_ivp(lambda t, x: _f(x, u), (0, 1.25), x0, rtol=1e-11, atol=1e-12, t_eval=np.arange(n + 1) * dt)
    np.testing.assert_allclose(path, ref.y[:3].T, atol=2e-5)


def test_horizon_steps_end_exactly_at_tau_and_respect_the_step():
    n, dt = horizon_steps(1.25, 0.02)
    assert n == 63 and n * dt == pytest.approx(1.25) and dt <= 0.02
    assert horizon_steps(1.0, 0.02) == (50, 0.02)


def test_central_difference_sensitivity_matches_a_direct_perturbation():
    x0 = np.zeros(12)
    x0[3] = 2.0
    u = np.array([0.2, 0.1, 0.3])
    n, dt = horizon_steps(1.25, 0.02)
    G = perturbed_positions(x0, u, COEF, dt, n, np.full(3, 1e-4))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-3
        direct = (rollout_positions(x0, u + e, COEF, dt, n) - rollout_positions(x0, u - e, COEF, dt, n)) / 2e-3
        np.testing.assert_allclose(G[:, :, j], direct, atol=1e-5)
    # Pitch moves +x, roll moves -y, u1 moves +z at tau: the signs the filter relies on.
    assert G[-1, 0, 2] > 0.5 and G[-1, 1, 1] < -0.5 and G[-1, 2, 0] > 0.3


@pytest.mark.parametrize("estimate", ESTIMATES)
@pytest.mark.parametrize("compensated", [False, True])
def test_forward_sensitivity_is_the_limit_of_central_differences(compensated, estimate):
    """The forward-mode G equals central differences up to their O(h^2) truncation error, on random states
    with small and large tilts (both branches of R(r) e_z; the compensated collective's floor at 0.5), with
    and without the observer's thrust scale and bias."""
    rng = np.random.default_rng(2)
    coef = coefficients(compensated, estimate)
    n, dt = horizon_steps(1.25, 0.02)
    scale = np.array([1.0, 0.4, 0.4])
    for trial in range(60):
        tilt = (0.2, 0.9, 1.3)[trial % 3]
        x0 = np.concatenate(
            [rng.uniform(0, 3, 3), rng.normal(size=3) * 2, rng.normal(size=3) * tilt, rng.normal(size=3)]
        )
        u = rng.uniform(-1, 1, 3) * scale
        t_idx = int(rng.integers(1, n + 1))
        G = position_sensitivity(x0, u, coef, dt, t_idx)
        coarse = perturbed_positions(x0, u, coef, dt, n, 1e-2 * scale)[t_idx]
        fine = perturbed_positions(x0, u, coef, dt, n, 1e-3 * scale)[t_idx]
        # Central differences converge to G quadratically: 10x smaller steps, ~100x smaller error.
        err_coarse, err_fine = np.abs(coarse - G).max(), np.abs(fine - G).max()
        assert err_fine <= 2e-6 and err_fine <= max(0.05 * err_coarse, 1e-9), (trial, err_coarse, err_fine)
    assert position_sensitivity(x0, u, coef, dt, 0).tolist() == np.zeros((3, 3)).tolist()


@pytest.mark.parametrize("estimate", ESTIMATES[:2])
@pytest.mark.parametrize("compensated", [False, True])
def test_rollout_with_sensitivity_equals_the_rollout_and_the_sensitivity_bit_for_bit(compensated, estimate):
    """One pass gives what the filter's iteration looked up: the path of :func:`rollout_positions` and, at
    every step k, the G of :func:`position_sensitivity` with ``n_steps = k`` (the same arithmetic)."""
    rng = np.random.default_rng(5)
    coef = coefficients(compensated, estimate)
    n, dt = horizon_steps(1.25, 0.02)
    for tilt in (0.2, 0.9, 1.3):
        x0 = np.concatenate(
            [rng.uniform(0, 3, 3), rng.normal(size=3) * 2, rng.normal(size=3) * tilt, rng.normal(size=3)]
        )
        u = rng.uniform(-1, 1, 3) * np.array([1.0, 0.4, 0.4])
        path = np.full((n + 1, 3), np.nan)
        G = np.full((n + 1, 3, 3), np.nan)
        rollout_with_sensitivity(x0, u, coef, dt, n, path, G)
        assert np.array_equal(path, rollout_positions(x0, u, coef, dt, n))
        for k in range(n + 1):
            assert np.array_equal(G[k], position_sensitivity(x0, u, coef, dt, k)), k
        assert np.any(G[n] != 0.0)


@pytest.mark.parametrize("compensated", [False, True])
def test_unit_scale_and_zero_bias_are_the_unbiased_model_bit_for_bit(compensated):
    """with_bias(coef, (0, 0, 0, 1)) and with_bias(coef, (0, 0, 0)) predict exactly what coef does: the
    decisions with the observer off (or at its start) do not depend on the estimate's terms."""
    rng = np.random.default_rng(7)
    coef = coefficients(compensated)
    n, dt = horizon_steps(1.25, 0.02)
    for tilt in (0.2, 0.9, 1.3):
        x0 = np.concatenate(
            [rng.uniform(0, 3, 3), rng.normal(size=3) * 2, rng.normal(size=3) * tilt, rng.normal(size=3)]
        )
        u = rng.uniform(-1, 1, 3) * np.array([1.0, 0.4, 0.4])
        for neutral in (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])):
            other = with_bias(coef, neutral)
            assert other.shape == (11,) and other[10] == 1.0
            assert np.array_equal(rollout_states(x0, u, other, dt, n), rollout_states(x0, u, coef, dt, n))
            assert np.array_equal(position_sensitivity(x0, u, other, dt, n), position_sensitivity(x0, u, coef, dt, n))


@pytest.mark.parametrize("compensated", [False, True])
def test_thrust_scale_multiplies_the_thrust_term_only(compensated):
    """v'(s) = v'(1) + (s - 1) thrust_acceleration: the scale multiplies R(r) e_z a and nothing else (the
    attitude loop and the drag keep their terms), at any tilt."""
    rng = np.random.default_rng(8)
    coef = coefficients(compensated)
    for tilt in (0.2, 0.9, 1.3):
        x = np.concatenate([rng.uniform(0, 3, 3), rng.normal(size=3), rng.normal(size=3) * tilt, rng.normal(size=3)])
        u = rng.uniform(-1, 1, 3) * np.array([1.0, 0.4, 0.4])
        one, scaled = np.empty(12), np.empty(12)
        derivative(x, u, with_bias(coef, np.array([0.1, 0.2, 0.3, 1.0])), one)
        derivative(x, u, with_bias(coef, np.array([0.1, 0.2, 0.3, 0.7])), scaled)
        expected = one.copy()
        expected[3:6] -= 0.3 * np.array(thrust_acceleration(x, u, coef))
        np.testing.assert_allclose(scaled, expected, atol=1e-12)
        assert np.linalg.norm(thrust_acceleration(x, u, coef)) > 1.0


def test_tilt_half_rise_time_matches_the_closed_form_of_a_critically_damped_loop():
    from aca_gym.shields.model import tilt_half_rise_time

    for omega in (3.0, 9.95, 30.0):  # r(t) = 1 - (1 + w t) e^{-w t} reaches 1/2 at w t = 1.67835
        assert tilt_half_rise_time(omega**2, 2.0 * omega) == pytest.approx(1.67835 / omega, rel=0.01)
    assert tilt_half_rise_time(99.1, 15.74) < 0.2, "the bundled AR.Drone model: far below tau / 2"
    assert tilt_half_rise_time(1.0, 1e6, limit=5.0) == pytest.approx(5.0, abs=0.01), "never there: the limit"
    with pytest.raises(ValueError, match="k_p2"):
        tilt_half_rise_time(0.0, 1.0)


def test_a_model_whose_loop_gains_are_not_positive_is_refused():
    from aca_gym.shields.config import ModelConfig

    for field in ("k_p1", "k_p2"):
        with pytest.raises(ValueError, match=field):
            ModelConfig.from_dict({field: 0.0})
