"""Soak and kill: a short shielded soak (no collision, no PyBullet body or memory leak), and SIGKILL during
``aca-gym evaluate``, ``attack`` and ``train`` leaves either no output or a complete one, and no temp file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

from aca_gym.atomic import write_json_atomic

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from soak import soak  # noqa: E402

POLL_S = 0.05
START_TIMEOUT_S = 40.0


def test_short_soak_has_no_collision_and_no_leak() -> None:
    # Long enough for many resets of each scenario: 8 episodes of 150 steps each between the two.
    result = soak(16_000, ("cluttered", "stress_slits"), seed=3, warmup_steps=1500, episode_steps=150)
    assert result.steps == 16_000
    assert result.collisions == 0
    for name, counts in result.bodies.items():
        assert len(counts) >= 40, name
        assert len(set(counts)) > 1, (name, counts)  # the rooms really were redrawn with other box counts
        # Whatever the draw, the bodies that are not its obstacles (vehicle, walls, markers) stay the same.
        assert len(set(result.other_bodies[name])) == 1, (name, result.other_bodies[name])
    assert result.rss_growth_mb < 5.0, result.summary()


# ------------------------------------------------------------------------------------------------ kills


def _start(args: list[str], cwd: Path, stderr: Path) -> subprocess.Popen:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    with open(stderr, "wb") as err:
        return subprocess.Popen(
            [sys.executable, "-m", "aca_gym.cli", *args],
            cwd=cwd,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=err,
        )


def _kill_when(proc: subprocess.Popen, ready: Callable[[], bool]) -> bool:
    """SIGKILL ``proc`` once ``ready()`` holds; True if it was killed (False: it had ended by itself)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while proc.poll() is None:
        if ready():
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
            return True
        assert time.monotonic() < deadline, "the command never reached the moment to kill it"
        time.sleep(POLL_S)
    return False


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time (s) of a running process, from /proc/PID/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _no_temp_files(folder: Path, killed_pid: int | None = None) -> None:
    """No temporary file in ``folder`` but, at most, one of the killed writer's own (a kill in the middle of
    a save cannot be cleaned up by the victim: atomic_path names it ".<name>.<host>-<pid>.<random><suffix>",
    never what a reader looks for, and the next write of that target removes it)."""
    leftovers = [p.name for p in folder.rglob(".*") if p.is_file()]
    others = [name for name in leftovers if killed_pid is None or f"-{killed_pid}." not in name]
    assert others == [] and len(leftovers) <= (killed_pid is not None), leftovers


def _json_is_absent_or_complete(path: Path, keys: tuple[str, ...]) -> None:
    if path.exists():
        data = json.loads(path.read_text())
        assert all(k in data for k in keys), sorted(data)


def test_sigkill_during_evaluate(tmp_path: Path) -> None:
    out, err = tmp_path / "out" / "eval.json", tmp_path / "stderr.txt"
    args = ["evaluate", "--policy", "reckless-random", "--scenario", "cluttered", "--episodes", "400"]
    proc = _start([*args, "--json", str(out)], tmp_path, err)
    # The progress bar's postfix (collisions so far) appears once the first episode has been flown.
    killed = _kill_when(proc, lambda: b"collisions" in err.read_bytes())
    assert killed, err.read_text()[-2000:]
    _json_is_absent_or_complete(out, ("runs",))
    if out.parent.exists():
        _no_temp_files(out.parent, proc.pid)


def test_sigkill_during_attack(tmp_path: Path) -> None:
    out, err = tmp_path / "out" / "attack.json", tmp_path / "stderr.txt"
    args = ["attack", "--method", "reactive", "--scenario", "stress_slits", "--budget", "400", "--seed", "1"]
    proc = _start([*args, "--json", str(out)], tmp_path, err)
    started: list[float] = []

    def flying() -> bool:
        # The search announces itself, then flies its rollouts: kill after 1 s of its CPU time in them.
        if not started:
            if b"shielded search" in err.read_bytes():
                started.append(_cpu_seconds(proc.pid))
            return False
        return _cpu_seconds(proc.pid) - started[0] >= 1.0

    killed = _kill_when(proc, flying)
    assert killed, err.read_text()[-2000:]
    _json_is_absent_or_complete(out, ("method", "rollouts", "collisions", "worst"))
    if out.parent.exists():
        _no_temp_files(out.parent, proc.pid)


def test_sigkill_during_train_keeps_complete_checkpoints(tmp_path: Path) -> None:
    config = tmp_path / "ppo.yaml"
    config.write_text("algo: ppo\nnet_arch: [16, 16]\nn_steps: 64\nbatch_size: 32\nn_epochs: 1\ncheckpoint_every: 64\n")
    out, err = tmp_path / "run", tmp_path / "stderr.txt"
    args = ["train", "--algo", "ppo", "--timesteps", "200000", "--config", str(config), "--no-progress"]
    proc = _start([*args, "--out", str(out)], tmp_path, err)
    checkpoints = out / "checkpoints"

    def two_checkpoints() -> bool:
        # Kill after the second so that the first is certainly complete and a save may be under way.
        return checkpoints.is_dir() and len(list(checkpoints.glob("model_*_steps.zip"))) >= 2

    killed = _kill_when(proc, two_checkpoints)
    assert killed, err.read_text()[-2000:]
    zips = sorted(checkpoints.glob("model_*_steps.zip"))
    assert len(zips) >= 2
    for path in zips:
        with zipfile.ZipFile(path) as zf:
            assert zf.testzip() is None, path
            assert {"data", "policy.pth"} <= set(zf.namelist()), (path, zf.namelist())
    _json_is_absent_or_complete(out / "train_summary.json", ("timesteps",))
    _no_temp_files(out, proc.pid)


def test_killed_writer_leaves_old_or_new_file(tmp_path: Path) -> None:
    # A child rewrites one JSON file in a loop; SIGKILL at some moment leaves the target parseable.
    target = tmp_path / "r.json"
    write_json_atomic(target, {"i": -1, "pad": "x"})
    code = (
        "import sys\nfrom aca_gym.atomic import write_json_atomic\n"
        f"for i in range(10**9): write_json_atomic({str(target)!r}, {{'i': i, 'pad': 'x' * 200000}})\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code])

    def advanced() -> bool:
        try:
            return json.loads(target.read_text())["i"] >= 3
        except (json.JSONDecodeError, OSError):
            raise AssertionError("the target was seen half-written") from None

    assert _kill_when(proc, advanced)
    data = json.loads(target.read_text())
    assert data["i"] >= 3 and len(data["pad"]) == 200000
    write_json_atomic(target, {"i": "after"})  # removes a temp that the kill may have left mid-write
    _no_temp_files(tmp_path)


def _child_holding_temp(target: Path) -> subprocess.Popen:
    """A child that opens ``atomic_path(target)``, writes half a file into the temp and waits there."""
    code = (
        "import time\nfrom aca_gym.atomic import atomic_path\n"
        f"with atomic_path({str(target)!r}) as tmp:\n"
        "    tmp.write_text('{\"half\": ')\n    print('ready', flush=True)\n    time.sleep(600)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert proc.stdout.readline().strip() == b"ready"
    return proc


def test_temp_file_of_a_killed_writer_is_removed_by_the_next_write(tmp_path: Path) -> None:
    target = tmp_path / "r.json"
    killed, alive = _child_holding_temp(target), _child_holding_temp(target)
    try:
        temps = {p.name for p in tmp_path.glob(".r.json.*")}
        assert len(temps) == 2 and all(f"-{c.pid}." in " ".join(temps) for c in (killed, alive)), temps
        killed.send_signal(signal.SIGKILL)
        killed.wait(timeout=30)
        assert len(list(tmp_path.glob(".r.json.*"))) == 2  # SIGKILL leaves the half-written temp behind
        write_json_atomic(target, {"ok": True})
        assert json.loads(target.read_text()) == {"ok": True}
        left = [p.name for p in tmp_path.glob(".r.json.*")]
        # The dead writer's temp is gone; the running writer's is kept (it will still replace the target).
        assert len(left) == 1 and f"-{alive.pid}." in left[0], left
    finally:
        for child in (killed, alive):
            if child.poll() is None:
                child.send_signal(signal.SIGKILL)
                child.wait(timeout=30)
