"""Learner-side options of the train config: the action a replay buffer stores, and ending on intervention."""

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

from aca_gym.agents.factory import make_env, shield_settings
from aca_gym.agents.policies import load_sb3_model
from aca_gym.agents.train_config import TRAIN_CONFIGS, load_train_config
from aca_gym.agents.training import build_model, make_training_env, train
from aca_gym.agents.wrappers import executed_action


class _Recorder(BaseCallback):
    """Per agent step: the action SB3 is about to store (policy space) and the executed one from the info."""

    def __init__(self):
        super().__init__()
        self.proposed, self.executed, self.intervened = [], [], []

    def _on_step(self) -> bool:
        info = self.locals["infos"][0]
        self.proposed.append(np.array(self.locals["buffer_actions"][0], dtype=np.float32))
        self.executed.append(executed_action(info))
        sub = info.get("substeps")
        self.intervened.append(bool(sub["intervened"]) if sub is not None else bool(info["shield"]["intervened"]))
        return True


def _short_sac(stored_action: str, action_repeat: int, timesteps: int = 160):
    cfg = load_train_config(
        "sac",
        net_arch=(16, 16),
        learning_starts=80,
        batch_size=16,
        buffer_size=1000,
        episode_seconds=3.0,
        checkpoint_every=0,
        action_repeat=action_repeat,
        stored_action=stored_action,
    )
    env = make_training_env(
        "default",
        shield=True,
        shield_config=shield_settings(None),
        episode_seconds=cfg.episode_seconds,
        n_envs=1,
        seed=3,
        action_repeat=cfg.action_repeat,
    )
    try:
        model = build_model(cfg, env, 3, None)
        recorder = _Recorder()
        model.learn(timesteps, callback=recorder)
    finally:
        env.close()
    buffer = model.replay_buffer.actions[: model.replay_buffer.pos, 0]
    return buffer, np.array(recorder.proposed), np.array(recorder.executed), np.array(recorder.intervened)


@pytest.mark.parametrize("action_repeat", [1, 5])
def test_the_replay_buffer_holds_the_executed_or_the_proposed_actions(action_repeat):
    """Seeded SAC behind the default shield (random warm-up, then its own policy): the shield intervenes on
    some steps, and the buffer holds exactly the executed actions in one mode and the proposed in the other."""
    for mode in ("proposed", "executed"):
        buffer, proposed, executed, intervened = _short_sac(mode, action_repeat)
        assert len(buffer) == len(proposed) == 160
        assert intervened.sum() >= 10  # the shield changed the action on these steps...
        changed = np.abs(proposed - executed).max(axis=1) > 1e-3
        assert changed.sum() >= 10 and not changed[~intervened].any()  # ...and only on these
        kept, other = (proposed, executed) if mode == "proposed" else (executed, proposed)
        np.testing.assert_allclose(buffer, kept, atol=1e-6)
        assert np.abs(buffer - other).max() > 0.1
        assert np.all(np.abs(buffer) <= 1.0)  # the policy's [-1, 1] space


def test_a_model_trained_on_executed_actions_saves_and_loads_back(tmp_path):
    cfg = tmp_path / "sac.yaml"
    cfg.write_text(
        "algo: sac\nnet_arch: [16, 16]\nlearning_starts: 50\nbatch_size: 16\nbuffer_size: 1000\n"
        "episode_seconds: 2.0\ncheckpoint_every: 0\nstored_action: executed\n"
    )
    summary = train(algo="sac", timesteps=120, out=tmp_path / "run", config=cfg, seed=1)
    assert summary["config"]["stored_action"] == "executed" and summary["timesteps"] == 120
    assert type(load_sb3_model(tmp_path / "run" / "model.zip")).__name__ == "SAC"


def test_ppo_refuses_executed_actions_and_bundled_defaults_are_unchanged():
    with pytest.raises(ValueError, match="PPOConfig.stored_action = 'executed'.*bias the ratio"):
        load_train_config("ppo", stored_action="executed")
    with pytest.raises(ValueError, match="stored_action.*'proposed', 'executed'"):
        load_train_config("sac", stored_action="flown")
    with pytest.raises(TypeError, match="end_on_intervention must be true or false"):
        load_train_config("td3", end_on_intervention="yes")
    for algo in TRAIN_CONFIGS:
        cfg = load_train_config(algo)
        assert cfg.stored_action == "proposed" and cfg.end_on_intervention is False


def test_end_on_intervention_terminates_on_the_first_intervened_step():
    """Same seed, same reckless commands: the plain shielded env runs on past its first intervention; the
    option ends the episode there (terminated, not truncated) with the same step's reward."""
    hover, pitch = np.zeros(3, dtype=np.float32), np.array([0.0, 0.0, 1.0], dtype=np.float32)
    plain = make_env("default", shield=True, episode_seconds=10.0)
    ending = make_env("default", shield=True, episode_seconds=10.0, end_on_intervention=True)
    try:
        plain.reset(seed=5)
        ending.reset(seed=5)
        for step in range(500):
            action = hover if step < 25 else pitch  # hover 0.5 s, then full tilt into whatever is ahead
            p = plain.step(action)
            e = ending.step(action)
            assert e[1] == p[1]
            if p[4]["shield"]["intervened"]:
                break
            assert not e[2] and "ended_on_intervention" not in e[4]
        assert p[4]["shield"]["intervened"] and not p[2] and step >= 25
        assert e[2] is True and e[3] is False and e[4]["ended_on_intervention"] is True
    finally:
        plain.close()
        ending.close()


def test_training_with_end_on_intervention_counts_the_ended_episodes(tmp_path):
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text(
        "algo: ppo\nn_steps: 128\nbatch_size: 64\nn_epochs: 1\nepisode_seconds: 4.0\ncheckpoint_every: 0\n"
        "end_on_intervention: true\n"
    )
    summary = train(algo="ppo", timesteps=256, out=tmp_path / "run", config=cfg, seed=2)
    assert summary["episodes_ended_on_intervention"] >= 1
    assert summary["episodes_ended_on_intervention"] <= summary["episodes"]
    assert summary["collision_episodes_during_training"] == 0


def test_end_on_intervention_without_the_shield_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="end_on_intervention .*needs the shield"):
        train(
            algo="ppo",
            timesteps=10,
            out=tmp_path / "run",
            shield=False,
            config_overrides={"end_on_intervention": True},
        )
    assert not (tmp_path / "run").exists()
    with pytest.raises(ValueError, match="end_on_intervention=True needs the shield"):
        make_env("default", shield=False, end_on_intervention=True)


def test_a_model_without_tensorboard_leaves_no_sb3_folder_in_the_temp_folder(tmp_path, monkeypatch):
    """SB3's default logger (no TensorBoard folder, ``verbose=0``) creates an empty ``SB3-<date>`` folder in the
    temp folder on every ``learn``; the models this library builds log nowhere instead."""
    import tempfile

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)
    cfg = load_train_config("ppo", n_steps=16, batch_size=16, n_epochs=1, checkpoint_every=0)
    env = make_training_env(
        "default", shield=False, shield_config=None, episode_seconds=cfg.episode_seconds, n_envs=1, seed=3
    )
    try:
        model = build_model(cfg, env, 3, None)
        model.learn(total_timesteps=16)
    finally:
        env.close()
    assert not list(tmp_path.glob("SB3-*"))
