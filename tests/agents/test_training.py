"""aca-gym train on tiny budgets: files, summary keys, zero collisions under the shield, configs validated."""

import json
from pathlib import Path

import pytest

from aca_gym.agents.policies import detect_algo, load_sb3_model
from aca_gym.agents.training import train
from aca_gym.constants import ALGOS
from aca_gym.train_config import PPOConfig, load_train_config

SUMMARY_KEYS = {"timesteps", "episodes", "collision_episodes_during_training", "intervention_rate", "wall_s", "fps"}


def test_ppo_under_the_shield_has_no_collision_episodes_1536_steps(tmp_path):
    """1,536 env steps of PPO (an untrained, random-acting policy) under the shield: 0 collision episodes."""
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text(
        "algo: ppo\nn_steps: 256\nbatch_size: 64\nn_epochs: 1\nepisode_seconds: 4.0\ncheckpoint_every: 1000\n"
    )
    summary = train(
        algo="ppo", timesteps=1536, out=tmp_path / "run", shield=True, scenario="default", seed=1, config=cfg
    )
    assert SUMMARY_KEYS <= set(summary)
    assert summary["timesteps"] >= 1536 and summary["episodes"] >= 3
    assert summary["collision_episodes_during_training"] == 0
    assert summary["intervention_rate"] > 0
    on_disk = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    assert on_disk["collision_episodes_during_training"] == 0 and on_disk["shield"] is True
    assert (tmp_path / "run" / "model.zip").is_file()
    assert list((tmp_path / "run" / "checkpoints").glob("model_*_steps.zip"))
    assert list((tmp_path / "run" / "tb").rglob("events.out.tfevents.*"))
    assert detect_algo(tmp_path / "run" / "model.zip") == "ppo"


def test_unshielded_learner_collides_2048_steps(tmp_path):
    """2,048 env steps of PPO without the shield: the (untrained) learner has collision episodes."""
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text(
        "algo: ppo\nn_steps: 512\nbatch_size: 128\nn_epochs: 1\nepisode_seconds: 10.0\ncheckpoint_every: 0\n"
    )
    summary = train(algo="ppo", timesteps=2048, out=tmp_path / "ppo", shield=False, config=cfg, seed=0)
    assert summary["collision_episodes_during_training"] >= 1
    assert summary["intervention_rate"] == 0.0 and summary["shield"] is False


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train_and_load_back(algo, tmp_path):
    cfg = tmp_path / f"{algo}.yaml"
    cfg.write_text(
        f"algo: {algo}\nnet_arch: [16, 16]\nlearning_starts: 100\nbatch_size: 16\n"
        "buffer_size: 1000\nepisode_seconds: 2.0\ncheckpoint_every: 0\n"
    )
    summary = train(algo=algo, timesteps=250, out=tmp_path / algo, shield=True, config=cfg, seed=2)
    assert summary["timesteps"] == 250 and summary["collision_episodes_during_training"] == 0
    model = load_sb3_model(tmp_path / algo / "model.zip")
    assert type(model).__name__ == algo.upper()


def test_bundled_train_configs_load_and_reject_bad_values(tmp_path):
    for algo in ALGOS:
        cfg = load_train_config(algo)
        assert cfg.algo == algo and "policy_kwargs" in cfg.sb3_kwargs()
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo: ppo\nn_epoch: 3\n")
    with pytest.raises(ValueError, match="unknown key 'n_epoch'"):
        load_train_config("ppo", bad)
    bad.write_text("algo: sac\n")
    with pytest.raises(ValueError, match="'sac'") as err:  # names the wrong value and the algo asked for
        load_train_config("ppo", bad)
    assert "'ppo'" in str(err.value)
    with pytest.raises(ValueError, match="clip_range"):
        PPOConfig(clip_range=0.0)
    with pytest.raises(ValueError, match="unknown algo"):
        load_train_config("a2c")


def test_intervention_penalty_needs_the_shield(tmp_path):
    with pytest.raises(ValueError, match="needs the shield"):
        train(algo="ppo", timesteps=10, out=tmp_path, shield=False, intervention_penalty=0.1)


def test_two_envs_use_subprocesses_and_count_every_episode(tmp_path):
    """--n-envs 2: SubprocVecEnv; episodes of both workers counted, still 0 collisions under the shield."""
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text("algo: ppo\nn_steps: 128\nbatch_size: 64\nn_epochs: 1\nepisode_seconds: 1.0\ncheckpoint_every: 0\n")
    summary = train(algo="ppo", timesteps=512, out=tmp_path / "run", shield=True, config=cfg, seed=5, n_envs=2)
    assert summary["n_envs"] == 2 and summary["timesteps"] >= 512
    assert summary["episodes"] >= 2 * (256 // 50)  # 1 s episodes = 50 steps per worker
    assert summary["collision_episodes_during_training"] == 0


def test_same_seed_same_training_run(tmp_path):
    """Two PPO runs of 256 steps with seed 3: identical episode counts and identical network weights."""
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text("algo: ppo\nn_steps: 128\nbatch_size: 64\nn_epochs: 2\nepisode_seconds: 1.0\ncheckpoint_every: 0\n")
    runs = [train(algo="ppo", timesteps=256, out=tmp_path / f"r{i}", shield=True, config=cfg, seed=3) for i in range(2)]
    assert runs[0]["episodes"] == runs[1]["episodes"]
    assert runs[0]["intervention_rate"] == runs[1]["intervention_rate"]
    a, b = (load_sb3_model(tmp_path / f"r{i}" / "model.zip") for i in range(2))
    for (name, pa), (_, pb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items(), strict=True):
        assert (pa == pb).all(), name


def test_a_run_that_fails_early_leaves_no_empty_tb_folder(tmp_path):
    """The folders SB3 makes before an error (tb/...) are removed; a file in them is kept."""
    from aca_gym.agents.training import _learn

    class Failing:
        def learn(self, **kwargs):
            (tmp_path / "run" / "tb" / "ppo_shield_1").mkdir(parents=True)
            raise RuntimeError("no progress bar")

    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="no progress bar"):
        _learn(Failing(), 10, [], True, "ppo_shield", out, created=True)
    assert not out.exists()
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(RuntimeError):
        _learn(Failing(), 10, [], True, "ppo_shield", out, created=False)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_a_sweep_seed_records_the_train_command_that_reproduces_it():
    """The command in a sweep seed's summary parses back to the same shield, horizon and config."""
    import shlex

    from aca_gym.agents.sweep import _train_command
    from aca_gym.cli import build_parser

    command = _train_command("sac", 300, 4, Path("/tmp/sw/seed_4"), True, "cluttered", "my sac.yaml", "cbf", 1.3)
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert (args.algo, args.timesteps, args.seed, args.out) == ("sac", 300, 4, "/tmp/sw/seed_4")
    assert (args.scenario, args.shield, args.tau, args.config, args.no_shield) == (
        "cluttered",
        "cbf",
        1.3,
        "my sac.yaml",
        False,
    )
    unshielded = build_parser().parse_args(
        shlex.split(_train_command("ppo", 9, 0, Path("o"), False, "default", None, "cbf", 1.3))[1:]
    )
    assert unshielded.no_shield and unshielded.shield is None and unshielded.tau is None
