"""Issue 24, round 2: what a new user hits on the default paths of the CLI (one-line errors before any work,
Ctrl-C keeping what finished, the shield's name and settings in every result, the compile notice)."""

import importlib
import json
import sys

import pytest

from aca_gym.cli import main


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ------------------------------------------------------------------ 1. --backend ray without Ray
@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--policy", "hover", "--episodes", "1"],
        ["rollout", "--policy", "hover", "--episodes", "1"],
        ["attack", "--method", "cma", "--budget", "1"],
        ["compare", "--shields", "none", "--episodes", "1"],
        ["sweep", "--algo", "ppo", "--seeds", "0", "--timesteps", "1", "--out", "SW"],
    ],
)
def test_backend_ray_without_ray_is_one_error_line(argv, monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError, as when it is not installed
    argv = [str(tmp_path / a) if a == "SW" else a for a in argv]
    assert main([*argv, "--backend", "ray"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"aca-gym {argv[0]}: error: --backend ray: ") and 'pip install "aca-gym[ray]"' in line


# ------------------------------------------------------------------ 2. every output path, before any work
def _forbid(monkeypatch, module: str, name: str) -> None:
    def never(*args, **kwargs):
        raise AssertionError(f"{module}.{name} ran although an output path is bad")

    monkeypatch.setattr(importlib.import_module(module), name, never)


#: (argv with OUT for the bad path, the work that must not start)
_OUTPUTS = [
    (["evaluate", "--policy", "hover", "--json", "OUT.json"], ("aca_gym.agents.runs", "evaluate_runs")),
    (["evaluate", "--policy", "hover", "--csv", "OUT.csv"], ("aca_gym.agents.runs", "evaluate_runs")),
    (["evaluate", "--policy", "hover", "--plot", "OUT.png"], ("aca_gym.agents.runs", "evaluate_runs")),
    (["evaluate", "--policy", "hover", "--video", "OUT.mp4"], ("aca_gym.agents.runs", "evaluate_runs")),
    (["rollout", "--policy", "hover", "--plot", "OUT.png"], ("aca_gym.agents.runs", "evaluate_runs")),
    (["attack", "--method", "cma", "--json", "OUT.json"], ("aca_gym.agents.adversary", "attack")),
    (["compare", "--json", "OUT.json"], ("aca_gym.agents.compare", "compare")),
    (["compare", "--plot", "OUT"], ("aca_gym.agents.compare", "compare")),
    (["identify", "--out", "OUT.yaml"], ("aca_gym.shields.identify", "run")),
    (["train", "--algo", "ppo", "--timesteps", "10", "--out", "OUT"], ("aca_gym.agents.training", "train")),
    (["sweep", "--algo", "sac", "--seeds", "0", "--timesteps", "9", "--out", "OUT"], ("aca_gym.agents.sweep", "sweep")),
    (["tau-sweep", "--json", "OUT.json"], ("aca_gym.agents.experiments", "tau_sweep")),
    (["experiment", "oblique", "--plot", "OUT.png"], ("aca_gym.agents.experiments", "run_experiment")),
    (["fly", "--record", "OUT.json"], ("aca_gym.agents.fly", "fly")),
    (["replay", "IN.json", "--video", "OUT.mp4"], ("aca_gym.agents.adversary", "load_attack_json")),
]


@pytest.mark.parametrize("where", ["under-a-file", "unwritable"])
@pytest.mark.parametrize(("argv", "work"), _OUTPUTS, ids=[" ".join(a[:1] + a[-2:-1]) for a, _ in _OUTPUTS])
def test_a_bad_output_path_is_named_before_any_work(argv, work, where, tmp_path, monkeypatch, capsys):
    """A parent that is a file, or a folder that cannot be written: one line naming the flag and the path the
    user gave (never a temporary file), exit 2, and the work never started."""
    _forbid(monkeypatch, *work)
    blocker = tmp_path / "f.csv"
    blocker.write_text("a file\n")
    base = str(blocker) if where == "under-a-file" else "/proc"
    flag = next(a for a in argv if a.startswith("--") and "OUT" in argv[argv.index(a) + 1])
    full = [a.replace("OUT", f"{base}/a").replace("IN.json", str(tmp_path / "in.json")) for a in argv]
    bad = full[argv.index(flag) + 1]
    assert main(full) == 2
    line = _one_error_line(capsys)
    assert f"error: {flag}: " in line and bad in line, line
    assert ".vm-" not in line and f".{bad.rsplit('/', 1)[1]}." not in line, "names the user's path, not a temp file"


@pytest.mark.parametrize("where", ["under-a-file", "unwritable"])
def test_the_atomic_writer_names_the_users_path(where, tmp_path):
    from aca_gym.atomic import write_json_atomic
    from aca_gym.cli import _one_line

    blocker = tmp_path / "f.csv"
    blocker.write_text("a file\n")
    target = f"{blocker}/a.json" if where == "under-a-file" else "/proc/a.json"
    with pytest.raises(OSError) as info:
        write_json_atomic(target, {"x": 1})
    line = _one_line(info.value)
    assert line.startswith(f"{target}: cannot write it: "), line
    assert ".a.json." not in line, "the temporary file is not named"
    assert blocker.read_text() == "a file\n"


# ------------------------------------------------------------------ 4. Ctrl-C with the process backend, under load
def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(p) for p in fh.read().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ", 1)[1][0] != "Z"
    except OSError:
        return False


@pytest.fixture
def busy_cores():
    """One busy-loop process per core for the test's length (a loaded machine)."""
    import os
    import subprocess

    procs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL)
        for _ in range(os.cpu_count() or 1)
    ]
    try:
        yield procs
    finally:
        for proc in procs:
            proc.kill()
            proc.wait(timeout=10)


#: When SIGINT comes: seconds after the workers exist (0: while they start and import), or after the first
#: finished episodes (None).
_SIGINT_AT = [0.0, 1.5, None]


def test_ctrl_c_with_the_process_backend_ends_promptly_under_load(tmp_path, busy_cores):
    """Ctrl-C (to the whole process group, as a terminal sends it) during ``evaluate --backend process
    --jobs 2`` on a loaded machine, at several moments: every time exit 130 within a bound, the JSON written
    with ``"interrupted": true`` (and what finished), no traceback, no worker left behind."""
    import os
    import re
    import signal
    import subprocess
    import threading
    import time

    bound = 20.0
    for k, delay in enumerate(_SIGINT_AT):
        out = tmp_path / f"ev{k}.json"
        proc = subprocess.Popen(
            [sys.executable, "-X", "faulthandler", "-m", "aca_gym.cli", "evaluate", "--policy", "reckless-wall"]
            + ["--no-shield"]
            + ["--episodes", "100000", "--episode-seconds", "0.2", "--backend", "process", "--jobs", "2"]
            + ["--json", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        err: list[str] = []
        stdout: list[str] = []
        progressed = threading.Event()

        def watch(stream=proc.stderr, sink=err, progressed=progressed) -> None:
            buf = ""
            while ch := stream.read(1):
                buf += ch
                if re.search(r"\b([2-9]|\d\d+)/100000\b", buf):
                    progressed.set()
            sink.append(buf)

        readers = [
            threading.Thread(target=watch, daemon=True),
            threading.Thread(target=lambda p=proc, out=stdout: out.append(p.stdout.read()), daemon=True),
        ]
        for reader in readers:
            reader.start()
        try:
            deadline = time.monotonic() + 120
            while len(_children(proc.pid)) < 2 and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.02)
            workers = _children(proc.pid)
            assert len(workers) >= 2, "the two workers started"
            if delay is None:
                assert progressed.wait(120), "episodes were flown before the interrupt"
            else:
                time.sleep(delay)
            os.killpg(proc.pid, signal.SIGINT)
            sent = time.monotonic()
            try:
                proc.wait(timeout=bound)
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGABRT)  # faulthandler: where it hangs, on stderr
                proc.wait(timeout=30)
                readers[0].join(timeout=10)
                pytest.fail(f"SIGINT {delay} s after the workers started: running {bound} s later: {''.join(err)}")
            took = time.monotonic() - sent
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        for reader in readers:
            reader.join(timeout=10)
        stderr = "".join(err)
        assert proc.returncode == 130, (delay, stderr)
        assert "interrupted" in stderr and "Traceback" not in stderr, stderr
        assert took < bound
        data = json.loads(out.read_text())
        assert data["interrupted"] is True
        finished = sum(r["episodes"] for r in data["runs"])
        assert finished < 100000 and (delay is not None or finished >= 2)
        if finished:
            assert "reckless-wall" in "".join(stdout), "the table of the finished episodes is printed"
        # Every child ends: the workers are killed and reaped before exit; multiprocessing's resource tracker (a
        # child too) ends when it reads EOF from the exited parent, which under this load can take a moment.
        deadline = time.monotonic() + 10.0
        while [pid for pid in workers if _alive(pid)] and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [pid for pid in workers if _alive(pid)], "no worker is left behind"
        assert not list(tmp_path.glob(".*")), "written atomically: no temporary file left"


# ------------------------------------------------------------------ 3. Ctrl-C in compare and attack keeps what finished
def _interrupt_after(monkeypatch, module: str, name: str, k: int, only=lambda task: True) -> list:
    """Patch ``module.name`` (an episode runner) to raise KeyboardInterrupt on its call after ``k`` counted ones."""
    mod = importlib.import_module(module)
    real, calls = getattr(mod, name), []

    def runner(task):
        if only(task):
            if len(calls) == k:
                raise KeyboardInterrupt
            calls.append(task)
        return real(task)

    monkeypatch.setattr(mod, name, runner)
    return calls


def test_ctrl_c_in_compare_keeps_the_finished_episodes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "cmp.json"
    calls = _interrupt_after(monkeypatch, "aca_gym.agents.compare", "fly_task", 3)
    argv = ["compare", "--shields", "default,none", "--episodes", "2", "--operators", "reckless-wall,hover"]
    code = main([*argv, "--seconds", "1", "--attack-budget", "0", "--no-progress", "--json", str(out)])
    assert code == 130 and len(calls) == 3
    captured = capsys.readouterr()
    assert "interrupted; 3 finished episodes kept" in captured.err and "Traceback" not in captured.err
    data = json.loads(out.read_text())
    assert data["interrupted"] is True
    assert [r["shield"] for r in data["rows"]] == ["default"] and data["rows"][0]["episodes"] == 3
    assert data["rows"][0]["slide_speed"] is None, "the oblique phase was not reached"
    assert captured.out.splitlines()[1].split()[:2] == ["default", "3"], "the table of what finished"
    assert not list(tmp_path.glob(".*"))


def test_ctrl_c_in_attack_keeps_the_finished_rollouts(tmp_path, monkeypatch, capsys):
    out = tmp_path / "att.json"
    calls = _interrupt_after(monkeypatch, "aca_gym.agents.adversary", "_run_task", 5, lambda t: t[0] == "fly")
    argv = ["attack", "--method", "reactive", "--budget", "4", "--seconds", "1", "--no-progress", "--json", str(out)]
    assert main(argv) == 130 and len(calls) == 5
    captured = capsys.readouterr()
    assert "interrupted; 5 finished rollouts kept" in captured.err and "Traceback" not in captured.err
    data = json.loads(out.read_text())
    assert data["interrupted"] is True and data["rollouts"] == 4 and data["unshielded"]["rollouts"] == 1
    assert "shielded" in captured.out and "unshielded" in captured.out
    from aca_gym.agents.adversary import replay

    assert replay(data)["clearance"] == data["worst"]["clearance"], "the kept worst rollout replays"


# ------------------------------------------------------------------ 5. which shield flew
def test_evaluate_records_the_shields_name_hash_and_settings(tmp_path, capsys):
    import csv
    import hashlib

    from aca_gym.shields.config import ShieldConfig

    js, cs = tmp_path / "ev.json", tmp_path / "ev.csv"
    argv = ["evaluate", "--policy", "hover", "--episodes", "1", "--episode-seconds", "0.2", "--shield", "cp"]
    assert main([*argv, "--compare", "--no-progress", "--json", str(js), "--csv", str(cs)]) == 0
    on, off = json.loads(js.read_text())["runs"]
    settings = ShieldConfig.load("cp").to_dict()
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:12]
    assert (on["shield"], on["shield_hash"], on["shield_settings"]) == ("cp", digest, settings)
    assert (off["shield"], off["shield_hash"], off["shield_settings"]) == (None, None, None)
    rows = list(csv.DictReader(cs.open()))
    assert [(r["shield"], r["shield_hash"]) for r in rows] == [("cp", digest), ("", "")]
    table = capsys.readouterr().out.splitlines()
    assert table[1].split()[2:4] == ["cp", digest] and table[2].split()[2:4] == ["off", "-"]
    assert ShieldConfig.load("default").to_dict() != settings, "the hash tells the shields apart"


def test_attack_and_compare_record_the_shields_hash(tmp_path, capsys):
    from aca_gym.agents.runs import shield_record
    from aca_gym.shields.config import ShieldConfig

    digest = shield_record("cp", ShieldConfig.load("cp"))["shield_hash"]
    out = tmp_path / "att.json"
    argv = ["attack", "--method", "reactive", "--shield", "cp", "--budget", "1", "--seconds", "0.5"]
    assert main([*argv, "--no-progress", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert (
        data["shield"] == "cp"
        and data["shield_hash"] == digest
        and f"shield cp, settings {digest}," in capsys.readouterr().out
    )
    out = tmp_path / "cmp.json"
    argv = ["compare", "--shields", "cp,none", "--episodes", "1", "--operators", "hover", "--seconds", "0.3"]
    assert main([*argv, "--attack-budget", "0", "--no-progress", "--json", str(out)]) == 0
    results = json.loads(out.read_text())["results"]
    assert results["cp"]["shield_hash"] == digest and results["none"]["shield_hash"] is None


# ------------------------------------------------------------------ 6. the compile notice
def test_a_cold_kernel_cache_is_announced_once(tmp_path, monkeypatch, capsys):
    from aca_gym import numba_cache

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "aca_gym-x"))
    monkeypatch.setattr(numba_cache, "_ANNOUNCED", False)
    assert numba_cache.cache_is_cold()
    assert numba_cache.announce_cold_cache() and not numba_cache.announce_cold_cache()
    err = capsys.readouterr().err
    assert err.count("compiling the shield's kernels once") == 1 and str(tmp_path / "aca_gym-x") in err
    (tmp_path / "aca_gym-x" / "shields_abc").mkdir(parents=True)
    (tmp_path / "aca_gym-x" / "shields_abc" / "filter.decide-1.py311.nbi").write_bytes(b"")
    monkeypatch.setattr(numba_cache, "_ANNOUNCED", False)
    assert not numba_cache.cache_is_cold() and not numba_cache.announce_cold_cache()
