"""A vehicle of one's own under the shield: its model is identified from flights (agents/vehicle_models.py).

The bundled vehicles keep their bundled models (the same object the shield always took); any other vehicle,
including a bundled one with a changed field, gets a model identified by ``aca-gym identify``'s procedure,
once per process, with a warning that says so.  A shielded episode of such a vehicle is then as safe as one of
a bundled vehicle: a few seeded episodes here (the batteries with unseen vehicles live in benchmarks/).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
import yaml

import aca_gym  # noqa: F401
from aca_gym.agents.evaluation import evaluate
from aca_gym.agents.factory import make_env
from aca_gym.agents.operators import make_operator
from aca_gym.agents.vehicle_models import is_bundled_vehicle, shield_model
from aca_gym.cli import main as cli_main
from aca_gym.model_registry import register_model_resolver, resolve_model
from aca_gym.shields import ACAShield
from aca_gym.shields.config import ShieldConfig, bundled_model
from aca_gym.vehicle import VehicleConfig

BUNDLED = Path(aca_gym.__file__).resolve().parents[1] / "configs" / "vehicles"


def _own_vehicle(tmp_path: Path, name: str, base: str = "crazyflie", **changes: Any) -> Path:
    """The bundled ``base`` vehicle with ``changes`` (its fields) and ``name``, written as a YAML file."""
    data = yaml.safe_load((BUNDLED / f"{base}.yaml").read_text(encoding="utf-8"))
    data.update(name=name, **changes)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_a_vehicle_of_ones_own_gets_an_identified_model_and_flies_shielded_without_collision(tmp_path):
    path = _own_vehicle(tmp_path, "heavier_nano", mass=0.034, max_rotor_thrust=0.2, drag_coefficient=0.45)
    with pytest.warns(UserWarning, match=rf"'heavier_nano' is not a bundled vehicle \(read from {path}\)"):
        shielded = make_env("stress_slabs", shield=True, episode_seconds=6.0, vehicle=str(path))
    model = shielded.model
    assert model.vehicle == "heavier_nano" and "vehicle_models" in model.command
    assert model.fit.r2_vx > 0.999 and model.fit.r2_vz > 0.999
    assert abs(model.k_drag - bundled_model("crazyflie").k_drag) > 0.05, "identified on this vehicle, not copied"
    unshielded = make_env("stress_slabs", shield=False, episode_seconds=6.0, vehicle=str(path))
    records = {}
    for name, env in (("shielded", shielded), ("unshielded", unshielded)):
        base = env.unwrapped
        operator = make_operator("reckless-climb-diagonal", base.room, base.command_limits, seed=0)
        records[name] = evaluate(env, operator, 6, seed=0)
        env.close()
    assert sum(r.collision for r in records["unshielded"]) >= 4, "the operator crashes this vehicle unshielded"
    assert not any(r.collision for r in records["shielded"]), [r.min_clearance for r in records["shielded"]]


def test_a_low_drag_vehicle_that_meets_the_identification_rooms_walls_fits_its_horizontal_rows(tmp_path):
    """Its excitation flights outrun the pull-back and touch the walls; those cycles are left out of the fit, so the
    horizontal R^2 reads what the model explains (before: 0.41 for this vehicle, 0.21 for red team 12's heavy_slow,
    from a few contact impulses) and the gate, which now includes those rows, accepts it."""
    from aca_gym.shields.identify import IDENTIFICATION_ROOM, ExcitationPolicy, fly

    path = _own_vehicle(tmp_path, "low_drag", base="ardrone2", drag_coefficient=0.25)
    vehicle = VehicleConfig.load(str(path))
    env = gymnasium.make("ACARoom-v0", room=IDENTIFICATION_ROOM, vehicle=vehicle, terminate_on_collision=False)
    centre = np.array(IDENTIFICATION_ROOM["size"]) / 2.0
    touched = [fly(env, ExcitationPolicy(centre, seed), 20.0, seed, centre).contacts.any() for seed in (1, 4)]
    env.close()
    assert all(touched), "the identification flights of this vehicle do meet the walls"
    with pytest.warns(UserWarning, match="not a bundled vehicle"):
        model = shield_model(vehicle)
    assert model.fit.r2_vx > 0.999 and model.fit.r2_vy > 0.999
    assert model.k_drag == pytest.approx(0.25, rel=0.02)


def test_a_bundled_name_with_a_changed_field_is_not_the_bundled_vehicle(tmp_path):
    changed = VehicleConfig.load(str(_own_vehicle(tmp_path, "crazyflie", drag_coefficient=0.9)))
    assert not is_bundled_vehicle(changed)
    assert is_bundled_vehicle(VehicleConfig.load("crazyflie"))
    assert is_bundled_vehicle(VehicleConfig.load(str(BUNDLED / "crazyflie.yaml"))), "the same file by path"
    with pytest.warns(
        UserWarning, match="'crazyflie' is not the bundled vehicle 'crazyflie': .* differs in drag_coeff"
    ):
        model = shield_model(changed)
    assert model.k_drag == pytest.approx(0.9, rel=0.05) and model != bundled_model("crazyflie")


def test_a_bundled_vehicle_keeps_its_bundled_model_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in ("ardrone2", "crazyflie"):
            env = ACAShield(gymnasium.make("ACARoom-v0", vehicle=name, disturbances={"mass_scale": 1.15}))
            assert env.model == bundled_model(name), "faults do not change the model: it is the nominal vehicle's"
            assert resolve_model(env.unwrapped, "tilt-compensated") is None
            env.close()
    assert shield_model(VehicleConfig.load("ardrone2"), "eq13") == bundled_model("ardrone2", "eq13")
    with pytest.raises(ValueError, match="model_structure"):
        shield_model(VehicleConfig.load("ardrone2"), "linear")


def test_the_model_is_identified_once_per_vehicle_and_is_the_same_every_time(tmp_path):
    path = str(_own_vehicle(tmp_path, "once_nano", mass=0.03))
    with pytest.warns(UserWarning) as caught:
        first = ACAShield(gymnasium.make("ACARoom-v0", vehicle=path)).model
    assert [Path(w.filename) for w in caught] == [Path(__file__)], "the warning names the user's line"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the second shield takes the cached model: no flights, no warning
        second = ACAShield(gymnasium.make("ACARoom-v0", vehicle=path)).model
    assert first == second


def test_the_model_registry_checks_its_resolvers_and_asks_them_in_order(tmp_path):
    with pytest.raises(TypeError, match="resolver"):
        register_model_resolver("no_colon_here")
    given = bundled_model("ardrone2")
    calls = []

    def resolver(base, structure):
        calls.append((base.vehicle_name, structure))
        return given if base.vehicle_name == "crazyflie" else None

    from aca_gym import model_registry

    register_model_resolver(resolver)
    try:
        model_registry._RESOLVERS.insert(0, model_registry._RESOLVERS.pop())  # ask it first
        env = ACAShield(gymnasium.make("ACARoom-v0", vehicle="crazyflie"))
        assert env.model == given and calls == [("crazyflie", "tilt-compensated")]
    finally:
        model_registry._RESOLVERS.remove(resolver)


def test_attack_and_replay_with_a_vehicle_yaml(tmp_path, capsys):
    path = _own_vehicle(tmp_path, "attack_nano", mass=0.03)
    out = tmp_path / "attack.json"
    argv = ["attack", "--method", "cma", "--scenario", "stress_slabs", "--vehicle", str(path), "--budget", "4"]
    with pytest.warns(UserWarning):
        assert cli_main([*argv, "--segments", "2", "--segment-steps", "25", "--json", str(out)]) == 0
    result = json.loads(out.read_text(encoding="utf-8"))
    assert result["vehicle"] == "attack_nano" and result["rollouts"] == 4
    capsys.readouterr()
    assert cli_main(["replay", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"clearance {result['worst']['clearance']:.3f} m" in printed
    assert np.isfinite(result["min_clearance"])


# Red team 11 (fresh session, 3,520 shielded episodes of 30 vehicles of its own): an AR.Drone whose attitude
# loop is over-damped (attitude_gain 20, rate_damping 60: half of a tilt step in 2.1 s) touched in 42 of 143
# operator x scenario episodes at tau = 1.25 s, the model fitting it perfectly (held-out error <= 1.1 cm).
# Its brakes act later than the horizon sees.  These are six of the 42 (seed 0, 10 s).
OVERDAMPED_TOUCHES = [
    ("default", "reckless-oblique"),
    ("default", "reckless-random"),
    ("default", "reckless-beeline"),
    ("cluttered", "reckless-oblique"),
    ("paper_boundary", "reckless-corner"),
    ("paper_boundary", "reckless-random"),
]


def _touches(path: Path, shield_config: Any = None) -> list[bool]:
    touched = []
    for scenario, operator in OVERDAMPED_TOUCHES:
        env = make_env(scenario, shield=True, shield_config=shield_config, episode_seconds=10.0, vehicle=str(path))
        base = env.unwrapped
        touched.append(
            evaluate(env, make_operator(operator, base.room, base.command_limits, seed=0), 1, seed=0)[0].collision
        )
        env.close()
    return touched


def test_a_slow_attitude_loop_needs_a_horizon_that_sees_its_brakes_act(tmp_path):
    from aca_gym.shields import model as shield_model_module

    path = _own_vehicle(tmp_path, "overdamped", base="ardrone2", attitude_gain=20.0, rate_damping=60.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the identification's note
        identified = shield_model(VehicleConfig.load(str(path)))
    half = shield_model_module.tilt_half_rise_time(identified.k_p2, identified.k_d)
    assert 1.9 < half < 2.3
    with pytest.raises(ValueError, match=r"tau = 1.25 s lies outside \[4.17, 5\] s.*'overdamped'"):
        make_env("default", shield=True, vehicle=str(path))  # refused, not raised behind the user's back
    floor = {"tau": 4.17}
    env = make_env("default", shield=True, shield_config=floor, vehicle=str(path))
    assert env.filter.n_steps * env.filter.dt >= 2.0 * half
    env.close()
    for name in ("ardrone2", "crazyflie"):  # the bundled vehicles keep the configured horizon
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert make_env("default", shield=True, vehicle=name).config.tau == 1.25

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert not any(_touches(path, floor)), "at the least accepted horizon: 0 of 6"
        no_floor = ShieldConfig.load(None).replace(horizon_per_half_rise=0.0)  # tau as configured: 1.25 s
        assert sum(_touches(path, no_floor)) >= 4, "without it these episodes touch (red team 11)"
    with warnings.catch_warnings(record=True):  # the paper's filter takes tau as given
        warnings.simplefilter("always")
        assert make_env("default", shield=True, shield_config="paper", vehicle=str(path)).config.tau == 1.25
    with pytest.raises(ValueError, match="horizon_per_half_rise = 5 .* beyond the accepted range"):
        make_env("default", shield=True, shield_config={"horizon_per_half_rise": 5.0}, vehicle=str(path))


@pytest.mark.parametrize(
    ("name", "changes", "match"),
    [
        ("tiny_arm", {"arm_length": 0.01}, "explains too little"),  # torque-limited: the attitude loop saturates
        ("wobbly", {"attitude_gain": 100.0, "rate_damping": 2.0}, "explains too little"),  # damping ratio 0.1
        ("heavy_inertia", {"inertia": [0.2, 0.2, 0.3]}, "must be > 0"),  # fitted k_p1 = 0 (was a ZeroDivisionError)
        # red team 12: 50 Hz physics under a stiff attitude loop, roll R^2 0.56: accepted at 0.5, 7 / 143 touched
        ("hz50_fast", {"physics_hz": 50, "attitude_gain": 900.0, "rate_damping": 40.0}, "roll rate R\\^2 = 0.5"),
    ],
)
def test_a_vehicle_the_model_cannot_predict_is_refused_with_a_clear_error(tmp_path, name, changes, match):
    path = _own_vehicle(tmp_path, name, base="ardrone2", **changes)
    with pytest.raises(ValueError, match=match):
        make_env("default", shield=True, vehicle=str(path))
    unshielded = make_env("default", shield=False, vehicle=str(path))  # the env itself flies it
    unshielded.reset(seed=0)
    assert np.isfinite(unshielded.step(np.zeros(3, dtype=np.float32))[0]).all()
    unshielded.close()


def test_a_copied_vehicle_that_keeps_the_bundled_name_is_named_by_its_file(tmp_path):
    path = _own_vehicle(tmp_path, "ardrone2", base="ardrone2", mass=0.45)
    copy = tmp_path / "my_drone.yaml"
    path.rename(copy)
    message = (
        rf"vehicle 'ardrone2' is not the bundled vehicle 'ardrone2' \(read from {copy}\): it keeps the bundled name "
        rf"but differs in mass 0.45 \(bundled 0.42\); give {copy} a name of its own"
    )
    with pytest.warns(UserWarning, match=message):
        env = ACAShield(gymnasium.make("ACARoom-v0", vehicle=str(copy)))
    assert env.unwrapped.vehicle_source == str(copy) and env.model.vehicle == "ardrone2"
    env.close()
    assert gymnasium.make("ACARoom-v0", vehicle="ardrone2").unwrapped.vehicle_source is None
