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


def test_a_checkpointed_run_resumes_without_flying_its_units_again(tmp_path, monkeypatch):
    ckpt, first, second = tmp_path / "ckpt.json", tmp_path / "a.md", tmp_path / "b.md"
    argv = ["--quick", "--parts", "faults", "--fault-sets", "mild", "--checkpoint", str(ckpt)]
    assert reliability.main([*argv, "--out", str(first)]) == 0
    units = json.loads(ckpt.read_text(encoding="utf-8"))["units"]
    assert len(units) == 2 * 2 * 2 * 2, "2 vehicles x 2 mild faults x 2 operators x 2 stress scenarios"

    flown = []
    monkeypatch.setattr(reliability, "fly_cell", lambda cell: flown.append(cell) or pytest.fail("flown again"))
    assert reliability.main([*argv, "--out", str(second)]) == 0
    assert not flown

    def table(path):
        return [line for line in path.read_text(encoding="utf-8").splitlines() if line.startswith("| ")]

    assert table(first) == table(second), "the resumed run's table is the first run's"
    assert "Resumed: 16 unit(s)" in second.read_text(encoding="utf-8")


def test_a_checkpoint_of_other_code_is_refused(tmp_path):
    ckpt = tmp_path / "ckpt.json"
    ckpt.write_text(json.dumps({"fingerprint": "0" * 16, "units": {}}), encoding="utf-8")
    argv = ["--quick", "--parts", "faults", "--fault-sets", "mild", "--checkpoint", str(ckpt)]
    with pytest.raises(SystemExit, match="written by other code"):
        reliability.main([*argv, "--out", str(tmp_path / "x.md")])


def test_the_code_fingerprint_follows_the_code_not_the_docs(tmp_path):
    for folder in reliability.CODE_DIRS:
        (tmp_path / folder).mkdir()
    (tmp_path / "shields" / "filter.py").write_text("a = 1\n", encoding="utf-8")
    before = reliability.code_fingerprint(tmp_path)
    (tmp_path / "shields" / "notes.md").write_text("words\n", encoding="utf-8")
    assert reliability.code_fingerprint(tmp_path) == before
    (tmp_path / "shields" / "filter.py").write_text("a = 2\n", encoding="utf-8")
    assert reliability.code_fingerprint(tmp_path) != before
