"""Issue 24, round 2 (loose ends): a closed stdout ends quietly, every shielded command announces a cold
kernel cache, replay names the shield that flew."""

import json
import subprocess
import sys

import pytest

from aca_gym.cli import main

_CLI = [sys.executable, "-m", "aca_gym.cli"]


# ------------------------------------------------------------------ a closed stdout
@pytest.mark.parametrize("argv", [["policies"], ["--help"], ["evaluate", "--help"], ["--version"]])
def test_a_closed_stdout_ends_quietly(argv):
    """The reader is gone before the command writes (its end of the pipe closed at once): no message on
    stderr and status 141, or 0 where argparse already drops the help text quietly (before: ``error: [Errno
    32] Broken pipe``, status 2)."""
    proc = subprocess.Popen([*_CLI, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    _, err = proc.communicate(timeout=120)
    assert err.decode() == "" and proc.returncode in ((0, 141) if "--help" in argv else (141,)), proc.returncode


def test_piped_into_head_prints_one_line_and_no_error():
    """``aca-gym policies | head -1``: one line, nothing on stderr, the pipeline's status (pipefail) 0 or 141."""
    command = " ".join([*_CLI, "policies"]) + " | head -1"
    proc = subprocess.run(
        ["bash", "-c", f"set -o pipefail; {command}"], capture_output=True, text=True, timeout=120, check=False
    )
    assert len(proc.stdout.splitlines()) == 1 and proc.stderr == "", proc.stderr
    assert proc.returncode in (0, 141)


# ------------------------------------------------------------------ the cold-cache notice
class _Stop(Exception):
    """Raised where the command's work would start (after its notice)."""


def _stop(*args, **kwargs):
    raise _Stop


#: (argv, where the work starts: module and attribute patched to raise _Stop)
_NOTICE = [
    (["train", "--algo", "ppo", "--timesteps", "10", "--out", "OUT"], ("aca_gym.agents.training", "_vec_env")),
    (
        ["sweep", "--algo", "ppo", "--seeds", "0", "--timesteps", "10", "--out", "OUT"],
        ("aca_gym.agents.sweep", "Executor"),
    ),
    (["experiment", "oblique"], ("aca_gym.agents.experiments", "make_env")),
    (["tau-sweep", "--taus", "1"], ("aca_gym.agents.experiments", "make_env")),
    (["fly", "--seconds", "1"], ("aca_gym.agents.flight.FlightSetup", "make_env")),
]


@pytest.mark.parametrize(("argv", "work"), _NOTICE, ids=[a[0] for a, _ in _NOTICE])
def test_shielded_commands_announce_a_cold_cache_before_the_work(argv, work, tmp_path, monkeypatch, capsys):
    import importlib

    from aca_gym import numba_cache

    monkeypatch.setattr(numba_cache, "cache_is_cold", lambda: True)
    monkeypatch.setattr(numba_cache, "_ANNOUNCED", False)
    module, name = work
    if module.endswith(".FlightSetup"):
        from aca_gym.agents.flight import FlightSetup

        monkeypatch.setattr(FlightSetup, name, _stop)
        monkeypatch.setattr(importlib.import_module("aca_gym.envs.render"), "gui_problem", lambda: None)
    else:
        monkeypatch.setattr(importlib.import_module(module), name, _stop)
    with pytest.raises(_Stop):
        main([str(tmp_path / "o") if a == "OUT" else a for a in argv])
    assert capsys.readouterr().err.count("compiling the shield's kernels once") == 1


def test_the_notice_is_silent_once_announced_and_in_workers(monkeypatch, capsys):
    import multiprocessing

    from aca_gym import numba_cache

    monkeypatch.setattr(numba_cache, "cache_is_cold", lambda: True)
    monkeypatch.setattr(numba_cache, "_ANNOUNCED", False)
    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())
    assert not numba_cache.announce_cold_cache() and capsys.readouterr().err == ""


# ------------------------------------------------------------------ replay names the shield that flew
def test_replay_prints_the_shields_name_and_settings_hash(tmp_path, capsys):
    from aca_gym.agents.adversary import replay
    from aca_gym.agents.runs import shield_record
    from aca_gym.shields.config import ShieldConfig

    digest = shield_record("cp", ShieldConfig.load("cp"))["shield_hash"]
    out = tmp_path / "att.json"
    argv = ["attack", "--method", "reactive", "--shield", "cp", "--budget", "1", "--seconds", "0.5"]
    assert main([*argv, "--no-progress", "--json", str(out)]) == 0
    capsys.readouterr()
    assert main(["replay", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert f"(shield on: cp, settings {digest}, " in line, line
    assert main(["replay", str(out), "--no-shield"]) == 0
    assert "(shield off, " in capsys.readouterr().out
    data = json.loads(out.read_text())
    again = replay(data)
    assert (again["shield"], again["shield_hash"]) == ("cp", digest) == (data["shield"], data["shield_hash"])
    assert again["shield_settings"] == ShieldConfig.load("cp").to_dict()
    assert replay(data, shielded=False)["shield"] is None


def test_flight_replay_names_the_shield_of_its_shielded_steps():
    from aca_gym.agents.flight import Flight, FlightSetup, describe_replay, replay_flight
    from aca_gym.agents.runs import shield_record
    from aca_gym.shields.config import ShieldConfig

    setup = FlightSetup(shield_config=ShieldConfig.load("default").to_dict(), steps=20)
    env = setup.make_env(True)
    try:
        flight = Flight(env, 0)
        for _ in range(20):
            flight.step([0.0, 0.0, 0.5], True)
            if flight.done:
                break
    finally:
        env.close()
    data = flight.to_json(scenario="default", shield="default", shield_config=setup.shield_config, disturbances={})
    digest = shield_record("default", ShieldConfig.load("default"))["shield_hash"]
    recorded = replay_flight(data)
    assert recorded.shield["shield_hash"] == digest
    assert f"shield on: default, settings {digest})" in describe_replay(data, recorded).splitlines()[0]
    off = replay_flight(data, shield=False)
    assert off.shield["shield"] is None and "shield off)" in describe_replay(data, off).splitlines()[0]
    paper = replay_flight(data, shield_config="paper")
    assert paper.shield["shield_hash"] == shield_record("paper", ShieldConfig.load("paper"))["shield_hash"]
