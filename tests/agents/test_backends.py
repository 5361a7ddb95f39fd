"""The executor layer (aca_gym.agents.backends): the same seeds give the same results on every backend."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from aca_gym.agents.backends import Executor, MapInterrupted, check_backend, map_episodes


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray with 2 workers for the module (starting Ray costs seconds); the executors reuse it.  Without
    the ``ray`` extra the Ray tests are skipped (CI, which installs every extra, fails on a skip: conftest.py)."""
    ray = pytest.importorskip("ray")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    yield
    if started:
        ray.shutdown()


def _runs_json(backend: str, jobs: int | None = None) -> str:
    from aca_gym.agents.runs import evaluate_runs

    runs, records = evaluate_runs(
        "reckless-oblique",
        episodes=3,
        seed=11,
        scenario="cluttered",
        shields=(True, False),
        episode_seconds=2.0,
        backend=backend,
        jobs=jobs,
    )
    assert [r.seed for r in records[0]] == [11, 12, 13]
    return json.dumps(runs, sort_keys=True)


def test_same_runs_on_serial_process_and_ray(local_ray):
    serial = _runs_json("serial")
    data = json.loads(serial)
    assert [r["shield"] for r in data] == ["default", None] and data[0]["steps"] > 0
    assert data[0]["delta_u_norm"]["max"] > 0.0, "a run the shield works in"
    assert _runs_json("process", 2) == serial
    assert _runs_json("ray", 2) == serial


def test_attack_gives_the_same_json_on_serial_and_ray(local_ray):
    from aca_gym.agents.adversary import attack

    def run(**kw):
        result = attack("cma", budget=6, seed=2, segments=2, segment_steps=20, **kw)
        result.pop("wall_s")
        return json.dumps(result, sort_keys=True)

    serial = run()
    assert json.loads(serial)["rollouts"] == 6
    assert run(backend="ray", jobs=2) == serial


def test_battery_gives_the_same_totals_on_serial_and_ray(local_ray):
    from aca_gym.agents.battery import run_battery

    kw = {"scenarios": ("default", "paper_edge"), "operators": ["reckless-wall", "reckless-random"], "seconds": 2.0}
    serial = run_battery({}, 2, seed=4, **kw)
    remote = run_battery({}, 2, seed=4, backend="ray", jobs=2, **kw)
    assert serial.episodes == remote.episodes == 8
    assert serial.__dict__ == remote.__dict__


def test_results_and_progress_come_in_task_order():
    seen: list[int] = []
    out = map_episodes(abs, [-3, 1, -2, 5, -4], "process", jobs=2, on_result=lambda i, r: seen.append(i))
    assert out == [3, 1, 2, 5, 4] and seen == [0, 1, 2, 3, 4]


def _interrupt_soon(delay: float) -> threading.Timer:
    timer = threading.Timer(delay, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    return timer


@pytest.mark.parametrize("backend", ["process", "ray"])
def test_ctrl_c_keeps_the_finished_tasks(backend, local_ray):
    """SIGINT while workers run: MapInterrupted with the tasks that finished, the rest stopped."""
    tasks = [0.0, 0.0] + [60.0] * 2
    with Executor(backend, jobs=2) as executor:
        executor.map(abs, [1, 2])  # workers up before the clock starts
        timer = _interrupt_soon(3.0)
        started = time.monotonic()
        with pytest.raises(MapInterrupted) as info:
            executor.map(time.sleep, tasks)
        timer.cancel()
    assert info.value.indices == [0, 1] and info.value.results == [None, None]
    assert time.monotonic() - started < 60.0, "the 60 s tasks were stopped, not awaited"


@pytest.mark.parametrize("backend", ["process", "ray"])
def test_ctrl_c_during_evaluate_keeps_what_finished(backend, tmp_path):
    """Ctrl-C (to the whole process group, as a terminal sends it) during evaluate --backend B: exit 130, the
    finished episodes summarised in the JSON, which says interrupted."""
    out = tmp_path / "ev.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "aca_gym.cli", "evaluate", "--policy", "reckless-wall", "--episodes", "400"]
        + ["--episode-seconds", "2", "--backend", backend, "--jobs", "2", "--json", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    err: list[str] = []
    progress: list[bool] = []

    def watch() -> None:
        buf = ""
        while True:
            ch = proc.stderr.read(1)
            if not ch:
                break
            buf += ch
            if re.search(r"\b([4-9]|\d\d+)/400\b", buf):
                progress.append(True)
        err.append(buf)

    reader = threading.Thread(target=watch, daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while not progress and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    assert progress, "episodes were flown before the interrupt"
    os.killpg(proc.pid, signal.SIGINT)
    stdout = proc.stdout.read()  # stderr is the reader's
    proc.wait(timeout=120)
    reader.join(timeout=10)
    stderr = "".join(err)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    data = json.loads(out.read_text())
    assert data["interrupted"] is True
    assert 4 <= data["runs"][0]["episodes"] < 400
    assert "reckless-wall" in stdout, "the table of the finished episodes is printed"


def test_bad_backend_and_address_are_named():
    with pytest.raises(ValueError, match="backend must be one of serial, process, ray, got 'gpu'"):
        check_backend("gpu")
    with pytest.raises(ValueError, match="address = 'auto' applies to backend 'ray' only"):
        check_backend("process", "auto")
    with pytest.raises(ValueError, match="address must be 'auto', 'HOST:PORT' or 'ray://HOST:PORT', got 'my cluster'"):
        check_backend("ray", "my cluster")
    with pytest.raises(ValueError, match="jobs must be an integer >= 1"):
        check_backend("process", jobs=0)
    from aca_gym.agents.runs import evaluate_runs

    with pytest.raises(ValueError, match="backend must be one of"):
        evaluate_runs("hover", episodes=1, backend="threads")


def test_an_unreachable_cluster_is_one_line_naming_the_address():
    """In a fresh process (this one may run the module's local Ray, which an executor would reuse)."""
    code = "from aca_gym.agents.backends import Executor; Executor('ray', '127.0.0.1:1').map(abs, [1, 2])"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    assert "ValueError: could not start the Ray cluster at 127.0.0.1:1" in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    "flags, fragment",
    [
        (["--backend", "gpu"], "--backend"),
        (["--address", "auto"], "--address: address = 'auto' applies to backend 'ray' only"),
        (["--backend", "ray", "--address", "not an address"], "--address: address must be"),
        (["--jobs", "0"], "--jobs"),
    ],
)
def test_cli_names_a_bad_backend_flag(flags, fragment):
    for command in (["evaluate", "--policy", "hover"], ["attack", "--method", "cma"]):
        proc = subprocess.run(
            [sys.executable, "-m", "aca_gym.cli", *command, "--episodes" if command[0] == "evaluate" else "--budget"]
            + ["100000", *flags],
            capture_output=True,
            text=True,
            timeout=60,
        )
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert proc.returncode == 2 and len(lines) == 1 and fragment in lines[0], proc.stderr


def test_missing_ray_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r'pip install "aca-gym\[ray\]"'):
        Executor("ray", jobs=2).map(abs, [1, 2])


def test_the_serial_path_never_imports_ray():
    code = (
        "import sys; from aca_gym.agents.runs import evaluate_runs; from aca_gym.cli import build_parser; "
        "build_parser(); evaluate_runs('hover', episodes=1, episode_seconds=0.1); "
        "assert 'ray' not in sys.modules, 'ray imported'"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_a_sweep_trains_each_seed_the_same_on_serial_and_process(tmp_path):
    from aca_gym.agents.sweep import parse_seeds, sweep

    assert parse_seeds("0,2-4") == [0, 2, 3, 4]
    with pytest.raises(ValueError, match="repeated"):
        parse_seeds("1,1")
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text("algo: ppo\nn_steps: 64\nbatch_size: 32\nn_epochs: 1\ncheckpoint_every: 0\n")
    kw = {"algo": "ppo", "seeds": [3, 5], "timesteps": 64, "config": str(cfg)}
    serial = sweep(out=tmp_path / "serial", **kw)
    parallel = sweep(out=tmp_path / "process", backend="process", jobs=2, **kw)
    assert serial["seeds"] == parallel["seeds"] == [3, 5]
    for key in ("timesteps", "episodes", "intervention_rate", "delta_u_norm_mean", "fallbacks"):
        assert [r[key] for r in serial["runs"]] == [r[key] for r in parallel["runs"]], key
    written = json.loads((tmp_path / "process" / "sweep_summary.json").read_text())
    assert written["seeds"] == [3, 5] and written["interrupted"] is False
    assert written["aggregate"]["fps"]["mean"] > 0
    for seed in (3, 5):
        assert (tmp_path / "process" / f"seed_{seed}" / "model.zip").is_file()
        assert json.loads((tmp_path / "process" / f"seed_{seed}" / "train_summary.json").read_text())["seed"] == seed
