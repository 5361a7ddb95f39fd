"""The aca-gym command line on tiny settings: outputs, the JSON/CSV contract, exit codes, one-line errors."""

import csv
import json
import subprocess
import sys

import pytest

from aca_gym.cli import main

RUN_KEYS = {"policy", "scenario", "shield", "episodes", "seed", "collision_episodes", "collision_rate",
            "collision_rate_ucb95", "success_rate", "mean_return", "steps", "intervention_rate",
            "delta_u_norm", "min_clearance", "fallbacks"}


def run_cli(*args):
    """Run ``python -m aca_gym.cli`` in a subprocess (exit code and streams as a user sees them)."""
    return subprocess.run([sys.executable, "-m", "aca_gym.cli", *args], capture_output=True, text=True,
                          timeout=300)


def test_help_lists_every_subcommand():
    proc = run_cli("--help")
    assert proc.returncode == 0
    for cmd in ("policies", "rollout", "evaluate", "train", "identify", "tau-sweep", "experiment"):
        assert cmd in proc.stdout


def test_policies_lists_operators_and_pretrained(capsys):
    assert main(["policies"]) == 0
    out = capsys.readouterr().out
    for name in ("reckless-wall", "reckless-beeline", "random", "hover", "pretrained"):
        assert name in out


def test_rollout_prints_one_line_per_episode(capsys):
    assert main(["rollout", "--policy", "reckless-wall", "--episodes", "2", "--seed", "3",
                 "--episode-seconds", "3"]) == 0
    lines = [l for l in capsys.readouterr().out.splitlines() if l.startswith("episode")]
    assert len(lines) == 2
    for line in lines:
        assert "steps" in line and "collision" in line and "min clearance" in line and "return" in line
    # The unshielded reckless pilot hits the wall within 3 s.
    assert all("collision yes" in line for line in lines)


@pytest.mark.parametrize("args, fragment", [
    (["evaluate", "--policy", "reckless-moon", "--episodes", "1"], "unknown policy 'reckless-moon'"),
    (["evaluate", "--policy", "hover", "--episodes", "-3"], "--episodes"),
    (["evaluate", "--policy", "/nonexistent/model.zip", "--episodes", "1", "--no-shield"], "does not exist"),
    (["evaluate", "--policy", "hover", "--episodes", "1", "--scenario", "no_such_room"], "no_such_room"),
    (["evaluate", "--policy", "hover", "--episodes", "1", "--plot", "out.txt"], "--plot"),
    (["train", "--algo", "a2c", "--timesteps", "10", "--out", "x"], "--algo"),
])
def test_bad_input_exits_nonzero_with_one_clear_line(args, fragment, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "aca_gym.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 2
    err_lines = [l for l in proc.stderr.splitlines() if l.strip() and not l.startswith("pybullet build")]
    assert len(err_lines) == 1, proc.stderr
    assert fragment in err_lines[0]
    assert "Traceback" not in proc.stderr


def test_evaluate_unshielded_json_and_csv_contract(tmp_path, capsys):
    js, cs = tmp_path / "runs.json", tmp_path / "runs.csv"
    assert main(["evaluate", "--policy", "reckless-corner", "--episodes", "2", "--seed", "5", "--no-shield",
                 "--episode-seconds", "4", "--json", str(js), "--csv", str(cs), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "reckless-corner" in out and "ucb95" in out
    runs = json.loads(js.read_text())["runs"]
    assert len(runs) == 1
    run = runs[0]
    assert RUN_KEYS <= set(run)
    assert set(run["delta_u_norm"]) == {"mean", "p95", "max"}
    assert run["shield"] is False and run["episodes"] == 2 and run["seed"] == 5
    assert run["collision_episodes"] == 2 and run["collision_rate"] == 1.0
    assert run["intervention_rate"] == 0.0 and run["fallbacks"] == 0
    rows = list(csv.DictReader(cs.open()))
    assert len(rows) == 1 and rows[0]["policy"] == "reckless-corner" and rows[0]["collision_episodes"] == "2"
    assert not list(tmp_path.glob(".*")), "no temporary files left behind"
