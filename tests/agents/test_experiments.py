"""The paper's experiments: the tau ordering of Fig. 4 and the Section V-D flights."""

import numpy as np
import pytest

from aca_gym.agents import experiments
from aca_gym.agents.evaluation import EpisodeRecord
from aca_gym.agents.experiments import (
    EXPERIMENTS,
    experiment_legs,
    format_experiment,
    halfspace_facets,
    response_metrics,
    run_experiment,
    tau_sweep,
)
from aca_gym.constants import EXPERIMENT_NAMES, TAU_SWEEP_TAUS
from aca_gym.geometry import facet_normals
from aca_gym.room import RoomConfig


def test_halfspace_facets_normal_and_plane():
    facets = halfspace_facets([2.0, 0.0, 0.0], [-1.0, 0.0, 0.0], half_size=10.0)
    np.testing.assert_allclose(facet_normals(facets), [[-1, 0, 0], [-1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(facets[:, :, 0], 2.0)


def test_response_metrics_on_synthetic_responses():
    t = np.arange(0, 10, 0.02)
    under = 5.0 - 5.0 * np.exp(-0.8 * t) * np.cos(2.0 * t)  # rings about 5
    over = 4.9 * (1 - np.exp(-0.5 * t))  # creeps toward 4.9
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
    else:  # Fig. 1: flown over the low box; unshielded it clears the box too and hits the far wall
        assert on["flew_over"] and on["z_min_over_box"] > 0.8
        assert off["flew_over"] and off["collision_with"] == "the wall x = Lx" and off["collision_time"] < 3.0
        assert "collision yes (the wall x = Lx at " in format_experiment(result)
    assert on["collision_with"] is None and on["collision_time"] is None


def test_unknown_experiment_names_the_known_ones():
    with pytest.raises(ValueError, match="name = 'moon'.*boundary"):
        run_experiment("moon")


def test_experiments_and_default_taus_come_from_the_constants():
    assert tuple(EXPERIMENTS) == EXPERIMENT_NAMES
    assert tuple(tau_sweep.__defaults__[0]) == TAU_SWEEP_TAUS


def _record(room, positions):
    return EpisodeRecord(seed=0, room=RoomConfig.coerce(room), positions=np.asarray(positions, dtype=np.float64))


def test_the_measurements_read_the_geometry_of_the_room_flown():
    """The same path measured in two rooms: the numbers follow the room's walls and its box."""
    x = np.linspace(0.5, 7.5, 200)
    path = np.stack([x, np.full_like(x, 2.5), 1.0 + 0.1 * np.sin(x)], axis=1)
    box = {"half_extents": [0.3, 2.0, 0.25], "yaw": 0.0}
    near = _record({"size": [8, 5, 3], "obstacles": [{**box, "center": [3.0, 2.5, 0.25]}]}, path)
    far = _record({"size": [8, 5, 3], "obstacles": [{**box, "center": [6.0, 2.5, 0.25]}]}, path)
    over_near = EXPERIMENTS["floor-protrusion"]["measure"](near, [])
    over_far = EXPERIMENTS["floor-protrusion"]["measure"](far, [])
    assert over_near["z_min_over_box"] == pytest.approx(np.min(path[(x > 2.7) & (x < 3.3), 2]))
    assert over_far["z_min_over_box"] == pytest.approx(np.min(path[(x > 5.7) & (x < 6.3), 2]))
    assert over_near["flew_over"] and over_far["flew_over"]
    # the pillar's edge nearest the start: a 45 deg pillar centred at x = 5 puts it at x = 5 - 0.4 sqrt 2
    pillar = _record(
        {
            "size": [8, 5, 3],
            "obstacles": [{"center": [5.0, 2.5, 1.5], "half_extents": [0.4, 0.4, 1.5], "yaw": np.pi / 4}],
        },
        [[1.0, 2.0, 1.5], [4.0, 2.0, 1.5]],
    )
    assert experiments._measure_edge(pillar, [])["closest_to_edge"] == pytest.approx(
        np.hypot(5.0 - 0.4 * np.sqrt(2.0) - 4.0, 0.5)
    )


def test_boundary_legs_fly_at_the_rooms_corners():
    legs = experiment_legs("boundary", RoomConfig.coerce({"size": [8.0, 4.0, 3.0]}))
    assert [leg["at"][:2] for leg in legs] == [[0.0, 0.0], [8.0, 0.0], [8.0, 4.0], [0.0, 4.0]]
    assert [leg["at"][:2] for leg in experiment_legs("boundary")][2] == [6.0, 5.0]  # paper_boundary: 6 x 5 m
    path = np.zeros((601, 3))
    path[150:] = [7.0, 0.0, 1.5]  # at the end of leg 2 (step 300), 1 m short of (8, 0)
    measured = EXPERIMENTS["boundary"]["measure"](_record({"size": [8.0, 4.0, 3.0]}, path), legs)
    assert measured["distance_to_corner_2"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"taus": ()}, "^taus"),
        ({"taus": (1.0, -0.5)}, "^taus"),
        ({"speed": 1.5}, "^speed"),
        ({"distance": 0.0}, "^distance"),
        ({"seconds": -1.0}, "^seconds"),
        ({"plot": "fig.txt"}, "^plot"),
    ],
)
def test_tau_sweep_errors_name_the_parameter_not_a_cli_flag(kwargs, match):
    with pytest.raises(ValueError, match=match) as err:
        tau_sweep(**kwargs)
    assert "--" not in str(err.value)


def test_output_paths_are_checked_before_anything_flies(tmp_path, monkeypatch):
    def no_flying(*args, **kwargs):
        raise AssertionError("flew before checking the output paths")

    monkeypatch.setattr(experiments, "make_env", no_flying)
    blocker = tmp_path / "a_file.csv"
    blocker.write_text("x")
    for call in (lambda **kw: tau_sweep((1.0,), **kw), lambda **kw: run_experiment("edge", **kw)):
        with pytest.raises(ValueError, match=r"^json_path = .*a_file\.csv is a file"):
            call(json_path=blocker / "out.json")
        with pytest.raises(ValueError, match=r"^json_path = .* is a folder"):
            call(json_path=tmp_path)
        with pytest.raises(ValueError, match=r"^plot = .*must end in"):
            call(plot=tmp_path / "fig.json")
    with pytest.raises(ValueError, match="^seconds"):
        run_experiment("edge", seconds=0.0)
