"""System identification recovers known coefficients from a stub plant, and writes a loadable model YAML."""

import argparse

import numpy as np
import pytest
from shield_stub_env import TRUE_MODEL, StubRoomEnv

from aca_gym.config import available_configs
from aca_gym.shield_config import ModelConfig, bundled_model, load_model_config
from aca_gym.shields import identify
from aca_gym.shields.model import model_coefficients


def _stub(tilt_compensation: bool) -> StubRoomEnv:
    """The stub plant with the Eq. 13 or the tilt-compensated collective (the 7th coefficient entry)."""
    env = StubRoomEnv(room=identify.IDENTIFICATION_ROOM, terminate_on_collision=False)
    if tilt_compensation:
        env._coef = model_coefficients(TRUE_MODEL, tilt_compensation=True)
    return env


@pytest.mark.parametrize("tilt_compensation", [False, True])
def test_each_structure_identifies_its_own_plant_and_not_the_other(tilt_compensation):
    """Each structure recovers a plant of its own structure; the other structure fits its vertical channel
    worse (R^2 of v_z') and predicts p(tau) worse on held-out flights."""
    env = _stub(tilt_compensation)
    own = identify.identify(env, flights=4, test_flights=2, seconds=12.0, seed=3, tilt_compensation=tilt_compensation)
    other = identify.identify(
        env, flights=4, test_flights=2, seconds=12.0, seed=3, tilt_compensation=not tilt_compensation
    )
    for name in ("k_drag", "k_p1", "k_p2", "k_d"):
        assert getattr(own, name) == pytest.approx(getattr(TRUE_MODEL, name), rel=0.02), name
    assert own.fit.r2_vz > 0.99 and own.fit.p_tau_error_max < 0.02
    assert other.fit.r2_vz < own.fit.r2_vz and other.fit.p_tau_error_max > 5 * own.fit.p_tau_error_max


def test_tilt_compensated_yaml_carries_its_structure(tmp_path):
    env = _stub(True)
    model = identify.identify(env, flights=2, test_flights=1, seconds=6.0, seed=1)
    text = identify.write_model_yaml(model, tmp_path / "m.yaml", tilt_compensation=True).read_text()
    assert "tilt_compensation: true" in text and "tilt-compensated" in text


def test_identification_recovers_the_plant_of_the_model_structure(tmp_path):
    """The stub's plant has exactly the model's structure (Eq. 13): the fit must find its coefficients."""
    env = StubRoomEnv(room=identify.IDENTIFICATION_ROOM, terminate_on_collision=False)
    model = identify.identify(
        env, flights=4, test_flights=2, seconds=12.0, seed=3, command="test", tilt_compensation=False
    )
    for name in ("k_drag", "k_p1", "k_p2", "k_d"):
        assert getattr(model, name) == pytest.approx(getattr(TRUE_MODEL, name), rel=0.02), name
    fit = model.fit
    assert min(fit.r2_vx, fit.r2_vy, fit.r2_vz, fit.r2_wx, fit.r2_wy) > 0.99
    assert fit.test_flights == 2 and 0.9 * 4 * 600 < fit.samples <= 4 * 600  # less the cycles in contact
    assert fit.p_tau_error_max < 0.02  # same structure: only integration and finite-difference error
    path = identify.write_model_yaml(model, tmp_path / "stub.yaml")
    again = load_model_config(path)
    assert again == model and not list(tmp_path.glob(".*"))  # atomic: no temporary left behind


def test_excitation_covers_the_command_range_and_stays_near_the_centre():
    env = StubRoomEnv(room=identify.IDENTIFICATION_ROOM, terminate_on_collision=False)
    centre = np.array([30.0, 30.0, 15.0])
    log = identify.fly(env, identify.ExcitationPolicy(centre, seed=0), 20.0, 0, centre)
    normalised = log.commands / env.command_limits
    assert normalised.min() == -1.0 and normalised.max() == 1.0
    assert np.abs(log.states[:, :3] - centre).max() < 25.0


def test_bundled_models_exist_for_both_vehicles_with_their_fit_and_command():
    for vehicle in ("ardrone2", "crazyflie"):
        assert vehicle in available_configs("models")
        model = load_model_config(vehicle)
        assert isinstance(model, ModelConfig) and model.vehicle == vehicle
        assert model.command.startswith(f"aca-gym identify --vehicle {vehicle}")
        assert model.fit.r2_vx > 0.9 and model.fit.r2_wx > 0.9 and model.fit.test_flights >= 1


def test_cli_arguments_and_bad_counts():
    parser = argparse.ArgumentParser()
    identify.add_arguments(parser)
    args = parser.parse_args(["--vehicle", "crazyflie", "--out", "x.yaml"])
    assert args.vehicle == "crazyflie" and args.flights == 24 and args.test_flights == 8
    assert args.structure == "tilt-compensated"
    assert parser.parse_args(["--out", "x.yaml", "--structure", "eq13"]).structure == "eq13"
    env = StubRoomEnv(room=identify.IDENTIFICATION_ROOM, terminate_on_collision=False)
    with pytest.raises(ValueError, match="flights"):
        identify.identify(env, flights=0)


def test_bundled_structures_default_tilt_compensated_and_the_papers_eq13():
    for vehicle in ("ardrone2", "crazyflie"):
        compensated, eq13 = bundled_model(vehicle), bundled_model(vehicle, "eq13")
        assert compensated.tilt_compensation and not eq13.tilt_compensation
        assert compensated.fit.r2_vz > 0.99 > eq13.fit.r2_vz  # the vertical channel the paper's model misses
        assert compensated.fit.p_tau_error_mean < eq13.fit.p_tau_error_mean
    with pytest.raises(ValueError, match="model_structure"):
        bundled_model("ardrone2", "eq14")


def test_cycles_in_contact_with_a_wall_are_left_out_of_the_fit_and_the_held_out_errors():
    """A wall's impulse is not in the model: a log with one bounce marked as a contact fits as the clean plant,
    the same bounce unmarked spoils the horizontal fit (red team 12's low-drag vehicle read R^2 0.21)."""
    env = StubRoomEnv(room=identify.IDENTIFICATION_ROOM, terminate_on_collision=False)
    centre = np.array([30.0, 30.0, 15.0])
    flown = [identify.fly(env, identify.ExcitationPolicy(centre, seed=s), 12.0, s, centre) for s in range(3)]
    assert all(log.contacts is not None for log in flown), "fly() records the env's collisions"
    # The stub's plant flies through its walls unchanged, so its logs are clean: drop their contact marks.
    logs = [identify.FlightLog(log.states, log.commands, log.dt) for log in flown]
    bounced = logs[0]
    held = np.flatnonzero(np.all(bounced.commands[70:] == bounced.commands[:-70], axis=1))
    k = int(held[0]) + 35  # inside a command held for 1.4 s, so that held-out windows span it
    states = bounced.states.copy()
    states[k + 1, 3] += 3.0  # a wall's push on v_x (m/s) and p_x (m): the state that ends cycle k
    states[k + 1 :, 0] += 0.1
    contacts = np.zeros(bounced.commands.shape[0], dtype=bool)
    contacts[k] = True
    marked = identify.FlightLog(states, bounced.commands, bounced.dt, contacts)
    unmarked = identify.FlightLog(states, bounced.commands, bounced.dt)
    assert marked.free_cycles().sum() == bounced.commands.shape[0] - 2 and unmarked.free_cycles().all()

    clean, r2_clean = identify.fit_model([marked, *logs[1:]], "stub")
    spoiled, r2_spoiled = identify.fit_model([unmarked, *logs[1:]], "stub")
    assert clean.k_drag == pytest.approx(TRUE_MODEL.k_drag, rel=0.02) and r2_clean["r2_vx"] > 0.99
    assert r2_spoiled["r2_vx"] < 0.9 < r2_clean["r2_vx"]
    errors_marked = identify.prediction_errors([marked], TRUE_MODEL, 1.0, tilt_compensation=False)
    errors_unmarked = identify.prediction_errors([unmarked], TRUE_MODEL, 1.0, tilt_compensation=False)
    assert errors_marked.max() < 0.02 < errors_unmarked.max(), "no held-out window spans the contact"
