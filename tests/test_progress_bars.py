"""Progress bars on stderr: one helper (aca_gym.agents.progress) for compare, attack and the long benchmarks,
each benchmark with --no-progress."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from aca_gym.agents.progress import add_progress_argument, step_bar

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_step_bar_writes_to_stderr_and_is_silent_when_off(capsys):
    step = step_bar(True, 3, "cells", unit="cell")
    for k in range(3):
        step(1, postfix=f"{k} / 3 shielded collided")
    step(0, close=True)
    captured = capsys.readouterr()
    assert captured.out == "" and "cells" in captured.err and "cell" in captured.err
    off = step_bar(False, 3, "cells")
    off(1, postfix="x")
    off(0, close=True)
    assert capsys.readouterr() == ("", "")
    parser = argparse.ArgumentParser()
    add_progress_argument(parser)
    assert parser.parse_args(["--no-progress"]).no_progress and not parser.parse_args([]).no_progress


class _Checkpoint:
    def get(self, part, item):
        return None

    def put(self, part, item, result):
        pass


class _Executor:
    def map(self, fn, items, on_result=None):
        out = []
        for i, item in enumerate(items):
            out.append(fn(item))
            on_result(i, out[-1])
        return out


@pytest.mark.parametrize("no_progress", [False, True])
def test_reliability_map_shows_a_bar_not_lines(no_progress, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import reliability

    args = argparse.Namespace(checkpoint=_Checkpoint(), executor=_Executor(), no_progress=no_progress)
    cell = {"shielded": {"collisions": 0, "episodes": 2}}
    assert reliability._map(lambda x: cell, range(4), args) == [cell] * 4
    err = capsys.readouterr().err
    assert "4 cells:" not in err, "no 'k/N cells' lines any more"
    assert ("cells:" in err and "/4 [" in err) != no_progress, err


@pytest.mark.parametrize("script", ["reliability.py", "safety_battery.py", "learning.py", "perception.py"])
def test_every_long_benchmark_takes_no_progress(script):
    proc = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), "--help"], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0 and "--no-progress" in proc.stdout, proc.stderr


@pytest.mark.parametrize("backend", ["serial", "process"])
def test_run_battery_reports_each_episode(backend):
    """The battery's on_episode hook (safety_battery.py's bar) sees every episode, on every backend."""
    from aca_gym.agents.battery import run_battery

    seen = []
    result = run_battery(
        None,
        2,
        operators=["hover"],
        scenarios=("default",),
        seconds=0.2,
        backend=backend,
        jobs=2,
        on_episode=seen.append,
    )
    assert len(seen) == 2 == sum(v[1] for v in result.per_pair.values())
    assert [rec.seed for rec in seen] == [0, 1]
