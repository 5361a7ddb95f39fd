"""Flights as data: record, replay bit for bit, the other setting's outcome, evaluate --policy FLIGHT.json."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

from aca_gym.agents.flight import (
    FLIGHT_FORMAT,
    Flight,
    FlightSetup,
    describe_replay,
    is_flight,
    load_flight,
    replay_flight,
)
from aca_gym.atomic import write_json_atomic
from aca_gym.shield_config import ShieldConfig

ROOM = {"size": [3.0, 2.5, 2.5], "obstacles": []}
UP = np.array([0.0, 0.0, 1.0], dtype=np.float32)


def _record(tmp_path, switches, seed: int = 1, shield: str | None = "default"):
    """Fly full pitch toward x = Lx with the shield switched per step; write FLIGHT.json."""
    setup = FlightSetup(room=ROOM, shield_config=ShieldConfig.load("default").to_dict(), steps=len(switches))
    env = setup.make_env(True)
    try:
        flight = Flight(env, seed)
        for on in switches:
            flight.step(UP, on)
            if flight.done:
                break
    finally:
        env.close()
    data = flight.to_json(
        scenario="default", room=ROOM, vehicle="ardrone2", shield=shield, shield_config=setup.shield_config
    )
    path = tmp_path / "flight.json"
    write_json_atomic(path, data)
    return path, flight


def test_shielded_flight_replays_bit_for_bit_and_unshielded_would_hit(tmp_path) -> None:
    path, flown = _record(tmp_path, [True] * 120)
    data = load_flight(path)
    assert is_flight(data) and data["format"] == FLIGHT_FORMAT
    for key in ("scenario", "vehicle", "shield", "seed", "start", "actions", "applied", "clearance", "collision"):
        assert key in data
    assert data["collision"] is False and data["interventions"] > 0
    assert len(data["positions"]) == data["steps"] + 1 == 121
    assert data["applied"] != data["actions"]  # the shield changed the command near the wall
    same = replay_flight(data)
    assert same.identical and same.flight.clearance == data["clearance"] and same.mode == "recorded"
    assert "bit for bit" in describe_replay(data, same)
    off = replay_flight(data, shield=False)
    assert off.collision and off.flight.steps < 120
    text = describe_replay(data, off)
    assert f"without the shield you would have hit the wall x = Lx at {off.flight.collision_time:.1f} s" in text
    assert off.flight.collision_time == pytest.approx(off.flight.steps * 0.02)


def test_unshielded_crash_with_the_shield_would_not_have_hit(tmp_path) -> None:
    path, flown = _record(tmp_path, [False] * 150, shield=None)
    data = load_flight(path)
    assert data["collision"] is True and data["collision_surface"] == "the wall x = Lx"
    assert replay_flight(data).identical
    on = replay_flight(data, shield_config="paper")
    assert not on.collision and on.flight.steps == data["steps"] is not None
    assert "with the shield (paper) you would not have hit the wall x = Lx at" in describe_replay(data, on)


def test_switching_the_shield_mid_flight_replays_bit_for_bit(tmp_path) -> None:
    switches = [i < 20 or i > 60 for i in range(120)]
    path, flown = _record(tmp_path, switches)
    data = load_flight(path)
    assert data["shield_on"][: flown.steps] == switches[: flown.steps]
    assert replay_flight(data).identical
    tampered = dict(data, clearance=[c + 1e-12 for c in data["clearance"]])
    assert not replay_flight(tampered).identical


def test_reset_history_does_not_change_a_flight(tmp_path) -> None:
    """A flight flown after another one in the same env (the fly tool's r key) replays in a fresh env."""
    setup = FlightSetup(room=ROOM, shield_config=ShieldConfig.load("default").to_dict(), steps=100)
    env = setup.make_env(True)
    rng = np.random.default_rng(0)
    try:
        first = Flight(env, 4)
        for _ in range(60):
            first.step(rng.uniform(-1, 1, 3).astype(np.float32), True)
            if first.done:
                break
        second = Flight(env, 4)
        for _ in range(100):
            second.step(UP, True)
            if second.done:
                break
    finally:
        env.close()
    data = second.to_json(
        scenario="default", room=ROOM, vehicle="ardrone2", shield="default", shield_config=setup.shield_config
    )
    assert replay_flight(json.loads(json.dumps(data))).identical


def test_bad_flight_files(tmp_path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        load_flight(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ValueError, match="not JSON"):
        load_flight(bad)
    bad.write_text(json.dumps({"worst": {}}))
    with pytest.raises(ValueError, match="not a flight record"):
        load_flight(bad)
    path, _ = _record(tmp_path, [True] * 5)
    data = json.loads(path.read_text())
    for change, match in (
        ({"actions": [[0, 0, 2]] * 5}, "in \\[-1, 1\\]"),
        ({"clearance": [0.1]}, "'clearance' must be a list with one entry per action"),
        ({"seed": -1}, "'seed' must be an integer >= 0"),
        ({"start": [1, 2]}, "'start' must be an object"),
    ):
        bad.write_text(json.dumps({**data, **change}))
        with pytest.raises(ValueError, match=match):
            load_flight(bad)


def test_evaluate_policy_flight_json(tmp_path) -> None:
    from aca_gym.agents.policies import check_policy, policy_catalog
    from aca_gym.agents.runs import evaluate_runs

    path, flown = _record(tmp_path, [True] * 80)
    assert check_policy(str(path)) == path
    assert any(name == "FLIGHT.json" for name, _ in policy_catalog())
    with pytest.raises(ValueError, match="does not apply to a flight record"):
        check_policy(str(path), "ppo")
    runs, records = evaluate_runs(str(path), episodes=2, seed=0, shields=(True, False), episode_seconds=2.0)
    for recs in records:
        for rec in recs:
            n = min(rec.steps, 80)
            np.testing.assert_array_equal(rec.commands[:n], np.asarray(flown.actions, dtype=np.float32)[:n])
            if rec.steps > 80:
                assert not rec.commands[80:].any()  # hover after the recording
    assert runs[0]["shield"] == "default" and runs[1]["shield"] is None


def test_cli_replay_of_a_flight(tmp_path, capsys) -> None:
    from aca_gym.agents.fly_cli import add_flight_replay_arguments, run_flight_replay

    path, _ = _record(tmp_path, [True] * 100)
    parser = argparse.ArgumentParser()
    add_flight_replay_arguments(parser)
    assert run_flight_replay(parser.parse_args([str(path)])) == 0
    assert "replayed bit for bit" in capsys.readouterr().out
    assert run_flight_replay(parser.parse_args([str(path), "--no-shield"])) == 0
    assert "without the shield you would have hit the wall x = Lx at" in capsys.readouterr().out
    with pytest.raises(ValueError, match="exclude each other"):
        run_flight_replay(parser.parse_args([str(path), "--no-shield", "--shield", "paper"]))


def test_fly_without_a_display_is_a_one_line_error(tmp_path) -> None:
    code = (
        "import sys; from aca_gym.agents.fly_cli import main; "
        f"sys.exit(main(['--seconds', '1', '--record', r'{tmp_path / 'f.json'}']))"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "DISPLAY"}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode == 2
    assert "needs a display: DISPLAY is not set" in run.stderr
    assert not (tmp_path / "f.json").exists()
    run = subprocess.run(
        [sys.executable, "-m", "aca_gym.agents.fly_cli", "--record", str(tmp_path / "f.txt")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert run.returncode == 2 and "--record" in run.stderr and "must end in .json" in run.stderr


def test_fly_cli_imports_nothing_heavy() -> None:
    heavy = "('pybullet', 'torch', 'stable_baselines3', 'pygame', 'aca_gym.agents.fly', 'aca_gym.envs.room_env')"
    code = f"import sys, aca_gym.agents.fly_cli; print(sorted(m for m in {heavy} if m in sys.modules))"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.stdout.strip() == "[]", run.stdout + run.stderr


def test_top_level_replay_dispatches_flights_and_rejects_shield_for_attacks(tmp_path, capsys) -> None:
    from aca_gym.cli import main

    path, _ = _record(tmp_path, [True] * 100)
    assert main(["replay", str(path), "--no-shield"]) == 0
    assert "without the shield you would have hit the wall x = Lx at" in capsys.readouterr().out
    attack = tmp_path / "attack.json"
    write_json_atomic(attack, {"method": "cma", "worst": {"actions": []}})
    assert main(["replay", str(attack), "--shield", "paper"]) == 2
    assert "--shield applies to a flight record" in capsys.readouterr().err
