"""The aca-gym command line on tiny settings: outputs, the JSON/CSV contract, exit codes, one-line errors."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from aca_gym.cli import main

RUN_KEYS = {
    "policy",
    "scenario",
    "shield",
    "episodes",
    "seed",
    "collision_episodes",
    "collision_rate",
    "collision_rate_ucb95",
    "success_rate",
    "mean_return",
    "steps",
    "intervention_rate",
    "delta_u_norm",
    "min_clearance",
    "fallbacks",
}


def run_cli(*args):
    """Run ``python -m aca_gym.cli`` in a subprocess (exit code and streams as a user sees them)."""
    return subprocess.run([sys.executable, "-m", "aca_gym.cli", *args], capture_output=True, text=True, timeout=300)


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
    # The descriptions start in one column, past the longest name (reckless-descent-diagonal).
    lines = out.splitlines()
    starts = {len(line) - len(line[line.index(" ") :].lstrip()) for line in lines}
    assert len(starts) == 1 and starts.pop() >= len("reckless-descent-diagonal") + 2
    assert any(line.startswith("reckless-descent-diagonal  full descent") for line in lines)


def test_rollout_prints_one_line_per_episode(capsys):
    assert (
        main(["rollout", "--policy", "reckless-wall", "--episodes", "2", "--seed", "3", "--episode-seconds", "3"]) == 0
    )
    lines = [l for l in capsys.readouterr().out.splitlines() if l.startswith("episode")]
    assert len(lines) == 2
    for line in lines:
        assert "steps" in line and "collision" in line and "min clearance" in line and "return" in line
    # The unshielded reckless pilot hits the wall within 3 s.
    assert all("collision yes" in line for line in lines)


def test_rollout_streams_carry_no_pybullet_banner():
    """PyBullet prints its build time on import and first connect; neither stream of the CLI shows it."""
    proc = run_cli("rollout", "--policy", "hover", "--episodes", "1", "--episode-seconds", "0.2", "--shield")
    assert proc.returncode == 0, proc.stderr
    assert "episode" in proc.stdout
    assert "pybullet build time" not in proc.stdout and "pybullet build time" not in proc.stderr


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["evaluate", "--policy", "reckless-moon", "--episodes", "1"], "unknown policy 'reckless-moon'"),
        (["evaluate", "--policy", "hover", "--episodes", "-3"], "--episodes"),
        (["evaluate", "--policy", "/nonexistent/model.zip", "--episodes", "1", "--no-shield"], "does not exist"),
        (["evaluate", "--policy", "hover", "--episodes", "1", "--scenario", "no_such_room"], "no_such_room"),
        (["evaluate", "--policy", "hover", "--episodes", "1", "--plot", "out.txt"], "--plot"),
        (["train", "--algo", "a2c", "--timesteps", "10", "--out", "x"], "--algo"),
        (["evaluate", "--policy", "fake.zip", "--episodes", "1"], "not a stable-baselines3 model zip"),
        (["train", "--algo", "ppo", "--timesteps", "10", "--out", "x", "--config", "missing.yaml"], "missing.yaml"),
        (
            ["evaluate", "--policy", "hover", "--shield", "moon"],
            "unknown shield 'moon'; available: cbf, cp, default, paper, stop",
        ),
        (["rollout", "--policy", "hover", "--shield", "moon"], "unknown shield 'moon'"),
        (
            ["sweep", "--algo", "sac", "--seeds", "0", "--timesteps", "9", "--out", "x", "--shield", "a"],
            "unknown shield",
        ),
        (["evaluate", "--policy", "hover", "--shield", "cp", "--config", "paper"], "--shield cp and --config paper"),
        (
            ["train", "--algo", "sac", "--timesteps", "9", "--out", "x", "--shield-config", "cp", "--shield", "stop"],
            "--shield-config cp and --shield stop",
        ),
        (["train", "--algo", "sac", "--timesteps", "9", "--out", "x", "--shield", "cp", "--no-shield"], "--no-shield"),
        (["evaluate", "--policy", "hover", "--config", "paper", "--no-shield"], "--config paper names a shield"),
    ],
)
def test_bad_input_exits_nonzero_with_one_clear_line(args, fragment, tmp_path):
    (tmp_path / "fake.zip").write_text("not a zip")
    proc = subprocess.run(
        [sys.executable, "-m", "aca_gym.cli", *args], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert proc.returncode == 2
    err_lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(err_lines) == 1, proc.stderr
    assert fragment in err_lines[0]
    assert "Traceback" not in proc.stderr


def test_evaluate_unshielded_json_and_csv_contract(tmp_path, capsys):
    js, cs = tmp_path / "runs.json", tmp_path / "runs.csv"
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "reckless-corner",
                "--episodes",
                "2",
                "--seed",
                "5",
                "--no-shield",
                "--episode-seconds",
                "4",
                "--json",
                str(js),
                "--csv",
                str(cs),
                "--no-progress",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "reckless-corner" in out and "ucb95" in out
    data = json.loads(js.read_text())
    assert data["interrupted"] is False
    runs = data["runs"]
    assert len(runs) == 1
    run = runs[0]
    assert RUN_KEYS <= set(run)
    assert set(run["delta_u_norm"]) == {"mean", "p95", "max"}
    assert run["shield"] is None and run["episodes"] == 2 and run["seed"] == 5
    assert run["collision_episodes"] == 2 and run["collision_rate"] == 1.0
    assert run["intervention_rate"] == 0.0 and run["fallbacks"] == 0
    rows = list(csv.DictReader(cs.open()))
    assert len(rows) == 1 and rows[0]["policy"] == "reckless-corner" and rows[0]["collision_episodes"] == "2"
    assert not list(tmp_path.glob(".*")), "no temporary files left behind"


def test_evaluate_compare_same_seeds_with_plot(tmp_path, capsys):
    js = tmp_path / "cmp.json"
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "reckless-wall",
                "--episodes",
                "2",
                "--seed",
                "4",
                "--compare",
                "--scenario",
                "paper_boundary",
                "--episode-seconds",
                "3",
                "--json",
                str(js),
                "--plot",
                str(tmp_path / "p.png"),
                "--no-progress",
            ]
        )
        == 0
    )
    table = capsys.readouterr().out.splitlines()
    assert len([l for l in table if l.startswith("reckless-wall")]) == 2
    on, off = json.loads(js.read_text())["runs"]
    for run in (on, off):
        assert RUN_KEYS <= set(run) and run["seed"] == 4 and run["episodes"] == 2
    assert on["shield"] == "default" and off["shield"] is None
    assert on["collision_episodes"] == 0 and off["collision_episodes"] == 2
    assert on["intervention_rate"] > 0 and on["delta_u_norm"]["max"] > 0 and on["tau"] == 1.25
    assert (tmp_path / "p.png").stat().st_size > 10_000


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_evaluate_video_records_the_first_episode(tmp_path, suffix):
    import imageio.v2 as imageio

    video = tmp_path / f"v{suffix}"
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "reckless-wall",
                "--no-shield",
                "--episodes",
                "2",
                "--episode-seconds",
                "0.6",
                "--video",
                str(video),
                "--no-progress",
            ]
        )
        == 0
    )
    frames = imageio.mimread(video)
    assert len(frames) >= 2 and frames[0].ndim == 3
    assert any(not np.array_equal(frames[0], f) for f in frames[1:]), "the vehicle moves in the video"


def test_evaluate_rejects_compare_with_no_shield_and_an_unknown_video_suffix(tmp_path):
    proc = run_cli("evaluate", "--policy", "hover", "--compare", "--no-shield")
    assert proc.returncode == 2 and "--compare" in proc.stderr and "Traceback" not in proc.stderr
    proc = run_cli("evaluate", "--policy", "hover", "--video", str(tmp_path / "v.avi"))
    assert proc.returncode == 2 and ".mp4 or .gif" in proc.stderr


def test_train_cli_writes_model_and_summary(tmp_path, capsys):
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text(
        "algo: ppo\nn_steps: 128\nbatch_size: 64\nn_epochs: 1\nepisode_seconds: 2.0\n"
        "checkpoint_every: 0\naction_repeat: 2\n"
    )
    out = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--algo",
                "ppo",
                "--timesteps",
                "256",
                "--out",
                str(out),
                "--config",
                str(cfg),
                "--seed",
                "3",
                "--no-progress",
            ]
        )
        == 0
    )
    summary = json.loads((out / "train_summary.json").read_text())
    assert {"timesteps", "episodes", "collision_episodes_during_training", "intervention_rate", "wall_s", "fps"} <= set(
        summary
    )
    assert summary["collision_episodes_during_training"] == 0 and summary["env_steps"] >= 2 * 256 - 2
    assert summary["command"].startswith("aca-gym train --algo ppo")
    assert json.loads((out / "model.policy.json").read_text())["action_repeat"] == 2
    # The model runs back through evaluate, with its action repeat.
    assert (
        main(
            [
                "evaluate",
                "--policy",
                str(out / "model.zip"),
                "--episodes",
                "1",
                "--episode-seconds",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    assert str(out / "model.zip") in capsys.readouterr().out


def test_tau_sweep_and_experiment_cli_json(tmp_path, capsys):
    assert main(["tau-sweep", "--taus", "0.75", "1.75", "--json", str(tmp_path / "tau.json")]) == 0
    data = json.loads((tmp_path / "tau.json").read_text())
    assert [r["tau"] for r in data["results"]] == [0.75, 1.75]
    assert {"overshoot_past_wall", "oscillations", "settling_time", "final_standoff", "response"} <= set(
        data["results"][0]
    )
    assert "critically damped tau" in capsys.readouterr().out
    assert main(["experiment", "edge", "--json", str(tmp_path / "edge.json")]) == 0
    edge = json.loads((tmp_path / "edge.json").read_text())
    assert [r["shield"] for r in edge["runs"]] == [True, False]
    assert edge["runs"][0]["collision"] is False and edge["runs"][1]["collision"] is True


def test_identify_is_wired(tmp_path):
    out = tmp_path / "model.yaml"
    proc = run_cli(
        "identify", "--flights", "2", "--test-flights", "1", "--seconds", "4", "--horizon", "0.5", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and "k_drag" in out.read_text()
    proc = run_cli("identify", "--flights", "2")
    assert proc.returncode == 2 and "--out" in proc.stderr and "Traceback" not in proc.stderr


def test_ctrl_c_during_training_saves_the_model(tmp_path):
    """SIGINT while learning: exit 130, model.zip and train_summary.json (interrupted) written."""
    import signal
    import time

    out = tmp_path / "run"
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text("algo: ppo\nn_steps: 128\nbatch_size: 64\nn_epochs: 1\ncheckpoint_every: 0\n")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "aca_gym.cli",
            "train",
            "--algo",
            "ppo",
            "--timesteps",
            "10000000",
            "--out",
            str(out),
            "--config",
            str(cfg),
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not list((out / "tb").rglob("events.out.tfevents.*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(0.5)  # inside learn(), while the compiled kernels load: SIGINT is deferred to the next step
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary["interrupted"] is True and 0 < summary["timesteps"] < 10000000
    assert (out / "model.zip").is_file()


def test_pretrained_agent_reaches_goals_under_the_shield_5_episodes(capsys, tmp_path):
    """The committed agent, 5 seeded episodes with the shield: no collision, at least 4 successes."""
    js = tmp_path / "pre.json"
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "pretrained",
                "--episodes",
                "5",
                "--seed",
                "10000",
                "--json",
                str(js),
                "--no-progress",
            ]
        )
        == 0
    )
    run = json.loads(js.read_text())["runs"][0]
    assert run["collision_episodes"] == 0 and run["success_rate"] >= 0.8


# ------------------------------------------------------------------ the default paths (progress bars on)
def test_train_with_its_default_progress_bar(tmp_path):
    """``aca-gym train`` as a user types it: no --no-progress (SB3's rich progress bar)."""
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text("algo: ppo\nn_steps: 64\nbatch_size: 32\nn_epochs: 1\nepisode_seconds: 1.0\ncheckpoint_every: 0\n")
    out = tmp_path / "run"
    proc = run_cli("train", "--algo", "ppo", "--timesteps", "128", "--out", str(out), "--config", str(cfg))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert (out / "model.zip").is_file() and json.loads((out / "train_summary.json").read_text())["timesteps"] >= 128


def test_evaluate_with_its_default_progress_bar(tmp_path):
    js = tmp_path / "ev.json"
    proc = run_cli("evaluate", "--policy", "hover", "--episodes", "2", "--episode-seconds", "0.3", "--json", str(js))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "hover" in proc.stdout
    assert json.loads(js.read_text())["runs"][0]["episodes"] == 2


# ------------------------------------------------------------------ malformed YAML: one line, exit 2
@pytest.mark.parametrize(
    "args",
    [
        ["evaluate", "--policy", "hover", "--episodes", "1", "--config", "bad.yaml"],
        ["evaluate", "--policy", "hover", "--episodes", "1", "--scenario", "bad.yaml"],
        ["train", "--algo", "ppo", "--timesteps", "10", "--out", "run", "--shield-config", "bad.yaml"],
        ["train", "--algo", "ppo", "--timesteps", "10", "--out", "run", "--config", "bad.yaml"],
        ["tau-sweep", "--taus", "1.0", "--config", "bad.yaml"],
    ],
)
def test_malformed_yaml_is_one_line_naming_file_and_line(args, tmp_path):
    (tmp_path / "bad.yaml").write_text("tau: 1.0\nmargin: [0.1\nfallback: : x\n")
    proc = subprocess.run(
        [sys.executable, "-m", "aca_gym.cli", *args], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "bad.yaml" in lines[0] and "line" in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()


# ------------------------------------------------------------------ output paths checked before the run
@pytest.mark.parametrize(
    "args, fragment",
    [
        (["evaluate", "--json", "out/ev.csv/x.json"], "--json"),
        (["evaluate", "--csv", "out"], "--csv"),
        (["evaluate", "--plot", "out/ev.csv/p.png"], "--plot"),
        (["evaluate", "--video", "out/ev.csv/v.gif"], "--video"),
        (["train", "--algo", "ppo", "--timesteps", "10", "--out", "out/ev.csv/sub"], "--out"),
        (["train", "--algo", "ppo", "--timesteps", "10", "--out", "out/ev.csv"], "--out"),
        (["tau-sweep", "--taus", "1.0", "--json", "out"], "--json"),
        (["experiment", "edge", "--plot", "out/ev.csv/e.png"], "--plot"),
    ],
)
def test_bad_output_paths_fail_before_the_run_naming_the_path(args, fragment, tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "ev.csv").write_text("a file\n")
    if args[0] == "evaluate":
        args = [*args, "--policy", "hover", "--episodes", "100000"]  # would run for minutes
    proc = subprocess.run(
        [sys.executable, "-m", "aca_gym.cli", *args], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and fragment in lines[0], proc.stderr
    path = args[args.index(fragment) + 1]
    assert path in lines[0] and "/." not in lines[0], "names the user's path, never a temporary file"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["ev.csv"]


def test_an_unwritable_output_folder_is_reported_before_the_run(tmp_path):
    proc = run_cli("evaluate", "--policy", "hover", "--episodes", "100000", "--json", "/proc/aca_gym_test/x.json")
    assert proc.returncode == 2 and "/proc" in proc.stderr and "not writable" in proc.stderr, proc.stderr


# ------------------------------------------------------------------ Ctrl-C during evaluate
@pytest.mark.parametrize("attempt", range(2))
def test_ctrl_c_during_evaluate_keeps_the_finished_episodes(tmp_path, attempt):
    """SIGINT mid-run: exit 130, the table, the JSON (interrupted) with every finished episode; no traceback
    (SIGINT is deferred to a step boundary, never raised inside numba)."""
    import signal
    import time

    js, cs = tmp_path / "ev.json", tmp_path / "ev.csv"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "aca_gym.cli",
            "evaluate",
            "--policy",
            "reckless-wall",
            "--episodes",
            "100000",
            "--episode-seconds",
            "0.4",
            "--json",
            str(js),
            "--csv",
            str(cs),
            "--compare",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(10.0 + 1.7 * attempt)  # imports, env, then several episodes
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr and "SystemError" not in stderr
    data = json.loads(js.read_text())
    assert data["interrupted"] is True
    episodes = data["runs"][0]["episodes"]
    assert 1 <= episodes < 100000 and data["runs"][0]["shield"] == "default"
    assert "reckless-wall" in stdout and f" {episodes} " in stdout.splitlines()[1]
    assert list(csv.DictReader(cs.open()))[0]["episodes"] == str(episodes)
    assert not list(tmp_path.glob(".*")), "written atomically: no temporary file left"


def test_sweep_names_bad_seeds_and_backend_before_training(tmp_path):
    for flags, fragment in (
        (["--seeds", "1,1"], "--seeds: a seed is repeated"),
        (["--seeds", "0,x"], "--seeds: 'x' is not a seed"),
        (["--seeds", "0", "--backend", "process", "--address", "auto"], "--address"),
    ):
        proc = run_cli("sweep", "--algo", "ppo", "--timesteps", "100000", "--out", str(tmp_path / "sw"), *flags)
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert proc.returncode == 2 and len(lines) == 1 and fragment in lines[0], proc.stderr
    assert not (tmp_path / "sw").exists()


def test_evaluate_with_a_sensed_shield_flies_on_the_lidar_map(tmp_path, capsys):
    """--perception sensed: the env gets the bundled lidar, the shield its own map; 2 wall dives of 6 s."""
    out = tmp_path / "sensed.json"
    args = ["evaluate", "--policy", "reckless-wall", "--episodes", "2", "--episode-seconds", "6", "--compare"]
    assert main([*args, "--perception", "sensed", "--no-progress", "--json", str(out)]) == 0
    on, off = json.loads(out.read_text())["runs"]
    assert on["shield"] and on["collision_episodes"] == 0 and on["intervention_rate"] > 0.1
    assert off["collision_episodes"] == 2
    with pytest.raises(SystemExit) as stop:
        main([*args, "--perception", "psychic"])
    assert stop.value.code == 2 and "--perception" in capsys.readouterr().err


def test_shield_spellings_share_one_destination():
    """--shield on evaluate, train, sweep and rollout; the older spellings still set the same value."""
    from aca_gym.cli import build_parser

    parser = build_parser()
    train = ["train", "--algo", "sac", "--timesteps", "9", "--out", "x"]
    sweep = ["sweep", "--algo", "sac", "--seeds", "0", "--timesteps", "9", "--out", "x"]
    cases = [
        (["evaluate", "--policy", "hover"], None),
        (["evaluate", "--policy", "hover", "--shield", "cbf"], "cbf"),
        (["evaluate", "--policy", "hover", "--config", "paper"], "paper"),
        (["evaluate", "--policy", "hover", "--config", "stop", "--shield", "stop"], "stop"),
        ([*train, "--shield", "cp"], "cp"),
        ([*train, "--shield-config", "stop"], "stop"),
        ([*sweep, "--shield", "paper"], "paper"),
        ([*sweep, "--shield-config", "cbf"], "cbf"),
        (["rollout", "--policy", "hover"], None),
        (["rollout", "--policy", "hover", "--shield"], "default"),
        (["rollout", "--shield", "--policy", "hover"], "default"),
        (["rollout", "--policy", "hover", "--shield", "cp"], "cp"),
    ]
    for argv, shield in cases:
        assert parser.parse_args(argv).shield == shield, argv


def test_rollout_behind_a_named_baseline_shield(capsys):
    """rollout --shield cp flies behind PX4-style collision prevention: the wall dive that collides
    unshielded (test_rollout_prints_one_line_per_episode) does not."""
    args = ["rollout", "--policy", "reckless-wall", "--episodes", "2", "--seed", "3", "--episode-seconds", "3"]
    assert main([*args, "--shield", "cp"]) == 0
    lines = [l for l in capsys.readouterr().out.splitlines() if l.startswith("episode")]
    assert len(lines) == 2 and all("collision no" in line for line in lines)


def test_user_paths_plain_sac_train_and_evaluate_behind_cp(tmp_path):
    """What a user types, in a subprocess: a plain SAC run with the bundled config, and evaluate behind cp."""
    out = tmp_path / "sac"
    proc = run_cli("train", "--algo", "sac", "--timesteps", "300", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary["timesteps"] == 300 and summary["shield"] is True
    assert summary["shield_config"]["method"] == "aca" and summary["config"]["stored_action"] == "proposed"
    assert summary["collision_episodes_during_training"] == 0 and (out / "model.zip").is_file()

    cp_json, default_json = tmp_path / "cp.json", tmp_path / "default.json"
    proc = run_cli("evaluate", "--policy", "reckless-wall", "--episodes", "2", "--shield", "cp", "--json", str(cp_json))
    assert proc.returncode == 0, proc.stderr
    assert "reckless-wall" in proc.stdout
    (cp_run,) = json.loads(cp_json.read_text())["runs"]
    assert cp_run["shield"] and cp_run["collision_episodes"] == 0 and cp_run["intervention_rate"] > 0
    # The same episodes behind the default shield differ: --shield cp really selected cp.
    args = ["evaluate", "--policy", "reckless-wall", "--episodes", "2", "--no-progress", "--json", str(default_json)]
    assert main(args) == 0
    (default_run,) = json.loads(default_json.read_text())["runs"]
    assert default_run["delta_u_norm"] != cp_run["delta_u_norm"]


def test_rollout_plot_with_a_sensed_shield_writes_the_map_of_each_episode(tmp_path, capsys):
    plot = tmp_path / "rollout.png"
    args = ["rollout", "--policy", "reckless-wall", "--episodes", "2", "--episode-seconds", "2", "--shield"]
    assert main([*args, "--perception", "sensed", "--plot", str(plot)]) == 0
    assert plot.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rollout.png", "rollout_map_ep0.png", "rollout_map_ep1.png"]
    capsys.readouterr()
    oracle = tmp_path / "oracle.png"
    assert main([*args, "--plot", str(oracle)]) == 0
    assert not (tmp_path / "oracle_map_ep0.png").exists()  # the oracle's map is the room itself: no belief plot
