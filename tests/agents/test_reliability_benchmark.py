"""The reliability benchmark (benchmarks/reliability.py) at its quick size: the fault sweeps' table and plot.

The full figures take hours (docs/results.md); here the quick sizes of two swept faults (2 sizes each, 2
operators x 2 stress scenarios x 1 episode of 3 s), so that the table, the raw rows and the plot that the
full run writes are checked on every change.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import reliability  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_quick_fault_sweeps_write_a_table_raw_rows_and_a_plot(tmp_path):
    out, raw, plot = tmp_path / "rel.md", tmp_path / "rel.json", tmp_path / "sweeps.png"
    argv = ["--quick", "--parts", "faults", "--fault-sets", "sweeps", "--out", str(out), "--json", str(raw)]
    assert reliability.main([*argv, "--plot", str(plot)]) == 0
    table = [line for line in out.read_text(encoding="utf-8").splitlines() if line.startswith("| ")]
    sweeps = list(reliability.fault_sweeps("ardrone2"))[:2]
    for name in sweeps:
        sizes = [line for line in table if line.startswith(f"| {name} |")]
        assert len(sizes) == 2, f"two sizes of {name} in the table"
    rows = json.loads(raw.read_text(encoding="utf-8"))["faults"]
    flown = [r for r in rows if "shielded" in r]
    labels = [r for r in rows if "margin_for_zero" in r]
    assert {r["fault"] for r in flown} == set(sweeps)
    assert len(labels) == 4 and all(r["margin_for_zero"] for r in labels)
    assert all(r["shielded"]["episodes"] == 1 and r["unshielded"]["episodes"] == 1 for r in flown)
    assert plot.read_bytes()[:8] == PNG_MAGIC
    assert not list(tmp_path.glob("*.tmp*")), "the plot is written atomically"


def test_plot_of_no_sweep_rows_is_an_error(tmp_path):
    mild_only = [{"fault": "mass +15%", "shielded": {"collisions": 0, "episodes": 1}}]
    with pytest.raises(ValueError, match="no fault-sweep rows"):
        reliability.plot_fault_sweeps(mild_only, tmp_path / "x.png")
