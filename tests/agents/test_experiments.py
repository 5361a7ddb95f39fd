"""The paper's experiments: the tau ordering of Fig. 4 and the Section V-D flights."""

import numpy as np
import pytest

from aca_gym.agents.experiments import halfspace_facets, response_metrics, run_experiment, tau_sweep
from aca_gym.geometry import facet_normals


def test_halfspace_facets_normal_and_plane():
    facets = halfspace_facets([2.0, 0.0, 0.0], [-1.0, 0.0, 0.0], half_size=10.0)
    np.testing.assert_allclose(facet_normals(facets), [[-1, 0, 0], [-1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(facets[:, :, 0], 2.0)


def test_response_metrics_on_synthetic_responses():
    t = np.arange(0, 10, 0.02)
    under = 5.0 - 5.0 * np.exp(-0.8 * t) * np.cos(2.0 * t)   # rings about 5
    over = 4.9 * (1 - np.exp(-0.5 * t))                       # creeps toward 4.9
    m_under = response_metrics(t, under, contact=5.0)
    m_over = response_metrics(t, over, contact=5.0)
    assert m_under["overshoot_past_wall"] > 0.5 and m_under["oscillations"] >= 2
    assert m_over["overshoot_past_wall"] == 0.0 and m_over["oscillations"] == 0
    assert m_over["settling_time"] > m_under["settling_time"] * 0.5
    assert m_over["final_standoff"] == pytest.approx(5.0 - m_over["final"])


def test_tau_sweep_small_tau_under_damped_large_tau_over_damped(tmp_path):
    """Fig. 4 with the paper's filter, 3 horizons: 0.5 s passes the wall, 1.25 s and 2.5 s do not."""
    result = tau_sweep(taus=(0.5, 1.25, 2.5), plot=tmp_path / "tau.png", json_path=tmp_path / "tau.json")
    by_tau = {r["tau"]: r for r in result["results"]}
    assert by_tau[0.5]["response"] == "under-damped" and by_tau[0.5]["overshoot_past_wall"] > 0.02
    assert by_tau[2.5]["response"] == "over-damped"
    assert result["critically_damped_tau"] == 1.25
    assert by_tau[2.5]["settling_time"] > by_tau[1.25]["settling_time"]
    assert (tmp_path / "tau.png").stat().st_size > 10_000 and (tmp_path / "tau.json").is_file()


@pytest.mark.parametrize("name", ["oblique", "floor-protrusion"])
def test_experiment_shield_prevents_the_crash(name, tmp_path):
    result = run_experiment(name, plot=tmp_path / "e.png", json_path=tmp_path / "e.json")
    on, off = result["runs"]
    assert on["shield"] and not off["shield"]
    assert not on["collision"] and off["collision"]
    assert on["min_clearance"] > 0
    if name == "oblique":  # Fig. 5: the tangential part of the command survives
        assert on["tangential_speed_while_sliding"] > 1.0
        assert abs(on["normal_speed_while_sliding"]) < on["tangential_speed_while_sliding"] / 3
    else:  # Fig. 1: flown over the low box
        assert on["flew_over"] and on["z_min_over_box"] > 0.8


def test_unknown_experiment_names_the_known_ones():
    with pytest.raises(ValueError, match="boundary"):
        run_experiment("moon")
