"""The per-cycle filter (docs/shield.md) on the model alone: pass-through, Eq. 10, re-linearisation, fallback."""

import numpy as np
import pytest

from aca_gym.room import RoomConfig
from aca_gym.shield_config import ModelConfig, ShieldConfig
from aca_gym.shields.filter import ACAFilter, default_weight
from aca_gym.shields.model import perturbed_positions

MODEL = ModelConfig(k_drag=0.3, k_p1=3.0, k_p2=100.0, k_p3=10.0, k_d=15.0)
LIMITS = np.array([1.0, 0.4, 0.4])
ROOM = RoomConfig.from_dict({"size": [6, 5, 3]})


def _filter(sensitivities="forward", **changes):
    f = ACAFilter(MODEL, ShieldConfig().replace(**changes), LIMITS, 0.3, sensitivities=sensitivities)
    f.set_source(ROOM)
    return f


def _state(p, v):
    x = np.zeros(12)
    x[:3], x[3:6] = p, v
    return x


def test_no_predicted_collision_passes_the_command_through_exactly():
    f = _filter()
    u = np.array([0.3, -0.1, 0.2])
    d = f.decide(_state([3, 2.5, 1.5], [0, 0, 0]), u)
    assert d.command is u and not d.intervened and not d.fallback
    assert np.array_equal(d.delta_u, np.zeros(3)) and d.delta_u_cost == 0.0 and d.time_to_collision == np.inf


def test_one_constraint_gives_eq_10_and_a_free_path():
    """Slow approach to the +x wall: one constraint at p(tau), no bound active -> du = b R^-1 a / a'R^-1 a."""
    f = _filter(constraint_time="tau", margin_mode="offset", normal="facet")
    x, u = _state([4.6, 2.5, 1.5], [1.0, 0, 0]), np.array([0.0, 0.0, 0.05])
    d = f.decide(x, u)
    assert d.intervened and not d.fallback and d.constraints == 1 and 0 < d.time_to_collision < 1.25
    G = f.sensitivity(x, u, f.n_steps)
    n = np.array([-1.0, 0.0, 0.0])
    a = G.T @ n
    b = -5.7 + 0.05 - n @ f.predict(x, u)[-1]
    R_inv_a = np.linalg.solve(default_weight(LIMITS), a)
    np.testing.assert_allclose(d.delta_u, b * R_inv_a / (a @ R_inv_a), rtol=1e-9)
    assert f.facets.first_hit(d.path)[2] == -1
    assert d.path[-1, 0] <= 5.7 - 0.05 + 1e-3  # the constrained p(tau) is where the constraint put it


@pytest.mark.parametrize("constraint_time", ["tau", "deepest"])
def test_corner_needs_several_constraints_and_the_result_respects_bounds(constraint_time):
    f = _filter(constraint_time=constraint_time, max_constraints=6)
    x = _state([5.0, 4.3, 0.8], [1.5, 1.2, -0.5])
    d = f.decide(x, np.array([-1.0, -0.4, 0.4]))  # full stick into the (+x, +y, floor) corner
    assert d.intervened and d.constraints >= 2
    assert np.all(np.abs(d.command) <= LIMITS + 1e-12)
    if not d.fallback:
        assert f.accepts(d.path)  # free, or entering at most 20% of the margin layer


def test_deepest_point_catches_an_overshoot_that_p_tau_misses():
    """Braking too gently: the path crosses the wall and comes back before tau (docs/shield.md).  The paper's
    constraint on p(tau) is already satisfied (du = 0, the collision stays); the deepest point fixes it."""
    x, u = _state([4.6, 2.5, 1.5], [2.5, 0, 0]), np.array([0.0, 0.0, -0.3])
    paper = _filter(constraint_time="tau", max_constraints=3, fallback="last")
    assert paper.predict(x, u)[:, 0].max() > 5.7 > paper.predict(x, u)[-1, 0]
    d = paper.decide(x, u)
    assert d.intervened and np.array_equal(d.delta_u, np.zeros(3))
    assert paper.facets.first_hit(d.path)[2] >= 0
    deepest = _filter(constraint_time="deepest", max_constraints=3)
    d = deepest.decide(x, u)
    assert d.intervened and not d.fallback and d.delta_u[2] < -0.01
    assert deepest.facets.first_hit(d.path)[2] == -1


def test_infeasible_problem_falls_back_to_a_braking_command():
    f = _filter()
    x = _state([5.2, 2.5, 1.5], [4.0, 0.5, 0.0])  # 0.5 m from the inflated wall at 4 m/s: cannot stop
    d = f.decide(x, np.array([0.0, 0.0, 0.4]))
    assert d.intervened and d.fallback and f.fallbacks == 1
    assert d.command[2] == pytest.approx(-0.4)  # full pitch back: braking against +x
    assert d.command[1] >= 0  # never toward +y motion (positive roll tilts toward -y)
    assert d.time_to_collision < 0.3


def test_paper_variant_saturates_instead_of_falling_back():
    """fallback="last": an infeasible problem is solved without the bounds and the command saturated, as
    the vehicle would clamp it (the paper has no bounds)."""
    f = _filter(fallback="last", max_constraints=3, constraint_time="tau")
    x = _state([5.2, 2.5, 1.5], [4.0, 0, 0])
    d = f.decide(x, np.array([0.0, 0.0, 0.4]))
    assert d.intervened and not d.fallback and f.fallbacks == 0
    assert d.command[2] == pytest.approx(-0.4) and np.all(np.abs(d.command) <= LIMITS)


@pytest.mark.parametrize(
    "v, normals, expected",
    [
        # at rest, nothing hit: level x (hold, climb, descend); the gentle candidates are level there too
        ([0.0, 0.0, 0.0], [], 3),
        # (braking = escaping = its corner (+x), sideways +-y, level, the gentle brake, the 0.25 s firm brake,
        # the approach-first brake) x 3 verticals (without an observer's estimate the trim tilt is level); the
        # 0.125 s firm brake from 1 m/s saturates to the full brake and is that candidate (the approach-first
        # one, scaled into the tilt square, differs from it in the last bit)
        ([-1.0, 0.0, 0.0], [np.array([1.0, 0.0, 0.0])], 21),
        ([-1.0, 0.0, -0.5], [np.array([1.0, 0.0, 0.0])], 21),  # the same (braking v_z is the full climb)
        # ceiling: (brake, its corner, sideways +-, level, the gentle and both firm brakes) x (hold, down, up);
        # no approach-first brake: the ceiling has no horizontal direction away from it
        ([0.5, 1.0, 0.0], [np.array([0.0, 0.0, -1.0])], 24),
    ],
)
def test_brake_candidates_are_distinct_and_all_there(v, normals, expected):
    """Coinciding horizontal choices are rolled out once; the distinct ones all remain."""
    out = _filter().brake_candidates(_state([3, 2.5, 1.5], v), normals)
    assert len(out) == expected
    assert all(not np.array_equal(a, b) for i, a in enumerate(out) for b in out[i + 1 :])
    assert all(np.all(np.abs(c) <= LIMITS + 1e-12) for c in out)


def test_sensitivities_central_is_the_finite_difference_and_forward_agrees_to_its_truncation_error():
    central, forward = _filter("central"), _filter()
    x, u = _state([5.0, 4.3, 0.8], [1.5, 1.2, -0.5]), np.array([-1.0, -0.4, 0.4])
    for t_idx in (1, 30, central.n_steps):
        expected = perturbed_positions(x, u, central.coef, central.dt, central.n_steps, central.fd)[t_idx]
        assert np.array_equal(central.sensitivity(x, u, t_idx), expected)
        np.testing.assert_allclose(forward.sensitivity(x, u, t_idx), expected, atol=1e-6)
    d_c, d_f = central.decide(x, u), forward.decide(x, u)
    assert d_c.constraints == d_f.constraints > 1 and d_c.fallback == d_f.fallback
    np.testing.assert_allclose(d_f.command, d_c.command, atol=1e-5)
    with pytest.raises(ValueError, match="sensitivities"):
        _filter("backward")
