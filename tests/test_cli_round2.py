"""Issue 24, round 2: what a new user hits on the default paths of the CLI (one-line errors before any work,
Ctrl-C keeping what finished, the shield's name and settings in every result, the compile notice)."""

import importlib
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
    (["sweep", "--algo", "a2c", "--seeds", "0", "--timesteps", "9", "--out", "OUT"], ("aca_gym.agents.sweep", "sweep")),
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
