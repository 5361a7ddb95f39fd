"""solve_min_change: exact against an independent reference (Lawson-Hanson least-distance programming via
scipy's NNLS) on hundreds of random problems, infeasibility against scipy's LP, and the closed form of Eq. 10."""

import numpy as np
import pytest
from scipy.optimize import linprog, nnls

from aca_gym.shields import InfeasibleError, solve_min_change
from aca_gym.shields.solver import solve_min_change_into, solve_min_change_warm


def _random_problem(rng, m, bounded=True):
    A = rng.normal(size=(m, 3))
    b = rng.normal(size=m)
    Q = rng.normal(size=(3, 3))
    R = Q @ Q.T + 0.2 * np.eye(3)
    lower = -rng.uniform(0.2, 2.0, 3) if bounded else np.full(3, -np.inf)
    upper = rng.uniform(0.2, 2.0, 3) if bounded else np.full(3, np.inf)
    return A, b, R, lower, upper


def _ldp_reference(A, b, R, lower, upper):
    """min |z| s.t. G z >= h by NNLS (Lawson & Hanson, ch. 23); du = L^{-T} z.  None if infeasible."""
    L_inv = np.linalg.inv(np.linalg.cholesky(R))
    finite_lo, finite_hi = np.isfinite(lower), np.isfinite(upper)
    rows = np.vstack([A, np.eye(3)[finite_lo], -np.eye(3)[finite_hi]])
    h = np.concatenate([b, lower[finite_lo], -upper[finite_hi]])
    if rows.shape[0] == 0:
        return np.zeros(3)
    G = rows @ L_inv.T
    E = np.vstack([G.T, h[None, :]])
    f = np.zeros(4)
    f[-1] = 1.0
    x, _ = nnls(E, f, maxiter=5000)
    r = E @ x - f
    if np.linalg.norm(r) < 1e-10:
        return None
    return L_inv.T @ (-r[:3] / r[3])


def _lp_feasible(A, b, lower, upper):
    res = linprog(np.zeros(3), A_ub=-A, b_ub=-b, bounds=list(zip(lower, upper, strict=True)), method="highs")
    return res.status == 0


def test_against_reference_on_600_random_problems_including_infeasible():
    rng = np.random.default_rng(1234)
    n_infeasible = n_feasible = 0
    for trial in range(600):
        A, b, R, lower, upper = _random_problem(rng, int(rng.integers(0, 8)), bounded=trial % 5 != 0)
        reference = _ldp_reference(A, b, R, lower, upper)
        assert (reference is not None) == _lp_feasible(A, b, lower, upper), trial
        if reference is None:
            n_infeasible += 1
            with pytest.raises(InfeasibleError):
                solve_min_change(A, b, R, lower, upper)
            continue
        n_feasible += 1
        du = solve_min_change(A, b, R, lower, upper)
        np.testing.assert_allclose(du, reference, atol=1e-9, rtol=0, err_msg=f"trial {trial}")
        assert np.all(A @ du >= b - 1e-9)
        assert np.all(du >= lower - 1e-12) and np.all(du <= upper + 1e-12)
    assert n_infeasible >= 100 and n_feasible >= 300  # both kinds were exercised


def test_kkt_conditions_hold_at_the_solution():
    """Stationarity 2 R du = A_act^T lam with lam >= 0 over the active rows (the optimality certificate)."""
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(300):
        A, b, R, lower, upper = _random_problem(rng, int(rng.integers(1, 6)))
        try:
            du = solve_min_change(A, b, R, lower, upper)
        except InfeasibleError:
            continue
        rows = np.vstack([A, np.eye(3), -np.eye(3)])
        rhs = np.concatenate([b, lower, -upper])
        active = np.abs(rows @ du - rhs) <= 1e-9
        lam, residual = nnls(rows[active].T, 2.0 * R @ du) if active.any() else (None, np.linalg.norm(du))
        assert residual <= 1e-8
        checked += 1
    assert checked > 100


def test_one_constraint_no_active_bound_is_the_closed_form_of_eq_10():
    rng = np.random.default_rng(3)
    for _ in range(200):
        A, b, R, _, _ = _random_problem(rng, 1)
        b = np.abs(b) + 0.1  # du = 0 infeasible, so the constraint is active
        du = solve_min_change(A, b, R, -1e6, 1e6)
        a = A[0]
        R_inv_a = np.linalg.solve(R, a)
        np.testing.assert_allclose(du, b[0] * R_inv_a / (a @ R_inv_a), rtol=1e-11, atol=1e-13)


def test_satisfied_constraints_give_exactly_zero():
    du = solve_min_change(np.eye(3), [-1.0, -2.0, 0.0], np.eye(3), -1, 1)
    assert np.array_equal(du, np.zeros(3))
    assert np.array_equal(solve_min_change(np.zeros((0, 3)), [], np.eye(3)), np.zeros(3))


def test_bound_only_infeasibility_and_parallel_contradiction():
    with pytest.raises(InfeasibleError):
        solve_min_change([[1.0, 0, 0]], [2.0], np.eye(3), -1, 1)
    with pytest.raises(InfeasibleError):
        solve_min_change([[1.0, 0, 0], [-1.0, 0, 0]], [0.5, 0.0], np.eye(3))
    # A degenerate but feasible one: an equality written as two halfspaces.
    du = solve_min_change([[1.0, 1, 0], [-1.0, -1, 0]], [1.0, -1.0], np.eye(3))
    np.testing.assert_allclose(du, [0.5, 0.5, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "args, match",
    [
        (([[1, 0, 0]], [1], -np.eye(3)), "positive definite"),
        (([[1, 0, 0]], [1], [[1, 2, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
        (([[1, 0]], [1], np.eye(3)), "A must have shape"),
        (([[1, 0, 0]], [1, 2], np.eye(3)), "b must have shape"),
        (([[np.nan, 0, 0]], [1], np.eye(3)), "finite"),
        (([[1, 0, 0]], [1], np.eye(3), [0, 0], None), "lower"),
    ],
)
def test_bad_input_is_a_value_error_naming_it(args, match):
    with pytest.raises(ValueError, match=match):
        solve_min_change(*args)


def test_a_warm_started_solve_equals_the_cold_one_bit_for_bit():
    """Halfspaces added one at a time, each solve warm-started from the last active set plus the new row (as
    the filter's iteration does), on random and on degenerate problems (repeated rows, a bound exactly
    tight): the same du bit for bit and the same active-set size as without the guess; the reported set is
    the active one (its rows hold with equality)."""
    rng = np.random.default_rng(11)
    L = np.linalg.cholesky(np.diag([1.0, 4.0, 4.0]))
    limits = np.array([1.0, 0.4, 0.4])
    hits = 0
    for trial in range(300):
        A = rng.normal(size=(8, 3))
        b = rng.normal(size=8) * 0.3
        if trial % 3 == 1:
            A[3] = A[1]  # a repeated halfspace: a degenerate optimum
            b[3] = b[1]
        command = rng.uniform(-1.0, 1.0, 3) * limits
        lower, upper = -limits - command, limits - command
        warm = np.empty(4, dtype=np.int64)
        n_warm = 0
        for m in range(1, 9):
            cold = np.empty(3)
            k_cold = solve_min_change_into(A[:m], b[:m], L, lower, upper, cold)
            warm[n_warm] = m - 1
            guess = warm[: n_warm + 1].copy()
            du = np.empty(3)
            k = solve_min_change_warm(A[:m], b[:m], L, lower, upper, du, warm, n_warm + 1)
            assert k == k_cold
            if k < 0:
                break
            assert np.array_equal(du, cold)
            hits += int(np.array_equal(np.sort(guess), np.sort(warm[:k])))
            for w in warm[:k]:  # the named rows are tight at du
                if w >= 0:
                    assert A[w] @ du == pytest.approx(b[w], abs=1e-9)
                else:
                    i, up = divmod(-1 - int(w), 2)
                    assert du[i] == pytest.approx(upper[i] if up else lower[i], abs=1e-12)
            n_warm = k
    assert hits > 100  # the guess is taken often enough to matter
