"""aca-gym compare on a tiny budget: every column and JSON key, the frozen rule, argument errors."""

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

from aca_gym.agents.compare import (
    ROW_COLUMNS,
    TABLE_COLUMNS,
    add_compare_arguments,
    compare,
    format_compare_table,
    frozen,
    run_compare,
)

OPERATORS = ["reckless-wall", "reckless-beeline"]


@pytest.fixture(scope="module")
def tiny():
    return compare(
        ["none", "default", "stop", "cp", "cbf"], 1, ["default"], operators=OPERATORS, seconds=3.0, attack_budget=2
    )


def test_every_row_has_every_column(tiny):
    assert [row["shield"] for row in tiny["rows"]] == ["none", "default", "stop", "cp", "cbf"]
    assert tiny["columns"] == list(ROW_COLUMNS) and set(TABLE_COLUMNS) < set(ROW_COLUMNS)
    for row in tiny["rows"]:
        assert set(row) == set(ROW_COLUMNS)
        assert row["episodes"] == 2
        assert 0.0 <= row["collision_ucb95"] <= 1.0
        assert row["attack_rollouts"] >= 1
    shielded = [row for row in tiny["rows"] if row["shield"] != "none"]
    assert all(
        row["decision_us_median"] > 0 and row["decision_us_p95"] >= row["decision_us_median"] for row in shielded
    )
    assert tiny["rows"][0]["decision_us_median"] is None and tiny["rows"][0]["du_mean"] == 0.0


def test_result_keys(tiny):
    assert {
        "shields",
        "scenarios",
        "operators",
        "episodes",
        "seed",
        "seconds",
        "attack_budget",
        "frozen",
        "rows",
    } <= set(tiny)
    for name in tiny["shields"]:
        r = tiny["results"][name]
        assert {
            "episodes",
            "collision_episodes",
            "collision_rate",
            "collision_rate_ucb95",
            "delta_u_norm",
            "beeline",
            "oblique",
            "decision_time_us",
            "attack",
            "per_scenario",
            "per_pair",
        } <= set(r)
        assert set(r["per_pair"]) == {f"default/{op}" for op in OPERATORS}
        assert set(r["delta_u_norm"]) == {"mean", "p95", "max"}
        assert set(r["beeline"]) == {"episodes", "successes", "success_rate", "frozen"}
        assert r["beeline"]["episodes"] == 1
        assert {"tangential_speed", "sliding_steps", "collision", "min_clearance"} <= set(r["oblique"])
        assert {"rollouts", "collisions", "min_clearance"} <= set(r["attack"])


def test_the_unshielded_wall_pilot_collides_and_the_shields_do_not(tiny):
    rows = {row["shield"]: row for row in tiny["rows"]}
    assert rows["none"]["collisions"] >= 1
    assert all(rows[name]["collisions"] == 0 for name in ("default", "stop", "cp", "cbf"))
    assert all(rows[name]["du_mean"] > 0 for name in ("default", "stop", "cp", "cbf"))


def test_same_seeds_give_the_same_numbers(tiny):
    again = compare(["stop"], 1, ["default"], operators=OPERATORS, seconds=3.0, attack_budget=0)
    a, b = tiny["results"]["stop"], again["results"]["stop"]
    for key in ("collision_episodes", "delta_u_norm", "beeline", "oblique", "min_clearance"):
        assert a[key] == b[key]
    assert again["results"]["stop"]["attack"] is None


def test_table_prints_one_line_per_shield(tiny):
    """The table's rows, then one line per shield naming its settings hash (``-`` for none)."""
    lines = format_compare_table(tiny).splitlines()
    n = len(tiny["rows"])
    assert len(lines) == 1 + 2 * n
    assert lines[1].startswith("none") and "-" in lines[1]
    for row, line in zip(tiny["rows"], lines[1 + n :], strict=True):
        digest = tiny["results"][row["shield"]]["shield_hash"]
        assert line.split() == ["settings", row["shield"], digest or "-"]
    assert lines[1 + n].split()[-1] == "-" and len(set(lines[2 + n :])) == n - 1


def test_du_per_component_adds_up_to_the_norm(tiny):
    """|du| per component: each component's mean is at most the norm's, and together they bound it
    (|du| <= |du_vz| + |du_roll| + |du_pitch| step by step, so for the means too)."""
    for row in tiny["rows"]:
        r = tiny["results"][row["shield"]]
        assert set(r["delta_u_abs"]) == {"vz", "roll", "pitch"}
        parts = [r["delta_u_abs"][c]["mean"] for c in ("vz", "roll", "pitch")]
        assert all(0.0 <= p <= r["delta_u_norm"]["mean"] + 1e-12 for p in parts)
        assert r["delta_u_norm"]["mean"] <= sum(parts) + 1e-12
        assert [row[f"du_{c}_mean"] for c in ("vz", "roll", "pitch")] == parts
    default = tiny["results"]["default"]["delta_u_abs"]
    assert default["pitch"]["p95"] > 0, "the wall pilot's full pitch is corrected in pitch"
    assert tiny["results"]["none"]["shield"] is None and tiny["results"]["default"]["shield"] == "default"


def test_frozen_rule():
    dt = 0.02
    steady = np.linspace(5.0, 1.0, 500)  # 0.4 m/s toward the goal: never frozen
    assert not frozen(steady, dt, success=False)
    stalled = np.concatenate([np.linspace(5.0, 3.0, 100), np.full(300, 3.0)])  # 6 s without progress
    assert frozen(stalled, dt, success=False)
    assert not frozen(stalled, dt, success=True)
    short = np.full(200, 3.0)  # 4 s: shorter than the window
    assert not frozen(short, dt, success=False)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"shields": ["nope"]}, "shields"),
        ({"shields": ["stop", "stop"]}, "shields"),
        ({"episodes": 0}, "episodes"),
        ({"scenarios": ["nowhere"]}, "scenarios"),
        ({"operators": ["pilot"]}, "operators"),
        ({"attack_budget": -1}, "attack_budget"),
        ({"seconds": 0.0}, "seconds"),
    ],
)
def test_bad_arguments_name_the_parameter(kwargs, field):
    args = {"shields": ["stop"], "episodes": 1, "scenarios": ["default"], **kwargs}
    with pytest.raises(ValueError, match=field):
        compare(args.pop("shields"), args.pop("episodes"), args.pop("scenarios"), **args)


def test_cli_writes_json_and_plots(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_compare_arguments(parser)
    out, plots = tmp_path / "out" / "compare.json", tmp_path / "plots"
    args = parser.parse_args(
        [
            "--shields",
            "default,cbf",
            "--episodes",
            "1",
            "--operators",
            "reckless-wall",
            "--seconds",
            "2",
            "--attack-budget",
            "0",
            "--json",
            str(out),
            "--plot",
            str(plots),
        ]
    )
    assert run_compare(args) == 0
    data = json.loads(out.read_text())
    assert [row["shield"] for row in data["rows"]] == ["default", "cbf"]
    assert data["rows"][0]["attack_collisions"] is None
    assert sorted(p.name for p in plots.glob("*.png")) == sorted(
        f"compare_{stem}.png" for stem in ("collisions", "delta_u", "beeline", "slide", "decision_time")
    )
    printed = capsys.readouterr().out
    assert "default" in printed and "cbf" in printed


def test_importing_the_module_imports_nothing_heavy():
    code = (
        "import sys, aca_gym; before = set(sys.modules); import aca_gym.agents.compare; "
        "print(sorted(m.split('.')[0] for m in set(sys.modules) - before))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    added = done.stdout
    for heavy in ("numpy", "gymnasium", "pybullet", "torch", "matplotlib", "stable_baselines3"):
        assert f"'{heavy}'" not in added
