"""The learning benchmark (benchmarks/learning.py) at a seeded toy size: its table, its resume, its options.

The full table trains 80 runs for an hour or more (docs/results.md); here one PPO seed of 256 decisions per
arm, one 1 s evaluation episode, so that the table's wiring (arms, train-only from the shielded runs, the
per-run result files a restart reuses) is checked on every change.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import learning  # noqa: E402

TOY = ["--algos", "ppo", "--scenarios", "default", "--seeds", "1", "--timesteps", "ppo=256"]
TOY += ["--eval-episodes", "1", "--episode-seconds", "1", "--arms", "unshielded,shielded,train-only"]


def _rows(markdown: str) -> dict[str, list[str]]:
    rows = {}
    for line in markdown.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 9 and cells[0] == "ppo":
            rows[cells[2]] = cells
    return rows


def test_toy_table_and_resume(tmp_path, capsys):
    out, work = tmp_path / "results.md", tmp_path / "work"
    out.write_text("# Results\n\nkept text\n", encoding="utf-8")
    assert learning.main([*TOY, "--out", str(out), "--workdir", str(work), "--json", str(tmp_path / "r.json")]) == 0
    text = out.read_text(encoding="utf-8")
    assert text.startswith("# Results\n\nkept text\n"), "the rest of the file is kept"
    rows = _rows(text)
    assert set(rows) == {"unshielded", "shielded", "train-only"}
    # Unshielded training has no intervention; shielded training does (a random PPO policy in a room).
    assert rows["unshielded"][6].startswith("0.000")
    assert float(rows["shielded"][6].split()[0]) > 0.0
    # train-only = the shielded runs deployed without the shield: same training columns, final = shield off.
    assert rows["train-only"][5:7] == rows["shielded"][5:7]
    assert rows["train-only"][4] == rows["train-only"][8]
    results = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    stored = sorted(p.parent.name for p in work.glob("*/result.json"))
    assert stored == ["ppo_default_shielded_0", "ppo_default_unshielded_0"]
    assert all(r["run"]["timesteps"] == 256 for r in results)

    # A restart with the same workdir reuses both runs (nothing trained) and writes the same table.
    capsys.readouterr()
    out2 = tmp_path / "again.md"
    assert learning.main([*TOY, "--out", str(out2), "--workdir", str(work)]) == 0
    err = capsys.readouterr().err
    assert err.count("reused") == 2
    assert _rows(out2.read_text(encoding="utf-8")) == rows


def test_timesteps_option():
    assert learning._timesteps("500") == 500
    assert learning._timesteps("sac=100,ppo=200") == {"sac": 100, "ppo": 200}
    assert learning._decisions({"sac": 100}, "ppo") == learning.DEFAULT_TIMESTEPS["ppo"]
    for bad, words in (("0", ">= 1"), ("td9=5", "unknown algorithm 'td9'"), ("sac=x", "not an integer")):
        with pytest.raises(argparse.ArgumentTypeError, match=words):
            learning._timesteps(bad)
