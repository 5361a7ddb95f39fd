"""The shield's contract with the wrappers beneath it (shields/chain.py): each is passed, protected or refused."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import (
    Autoreset,
    ClipAction,
    MaxAndSkipObservation,
    RecordEpisodeStatistics,
    RepeatAction,
    RescaleAction,
    StickyAction,
    TimeAwareObservation,
    TransformAction,
)
from shield_stub_env import TRUE_MODEL, StubRoomEnv
from stable_baselines3.common.monitor import Monitor

import aca_gym  # noqa: F401
from aca_gym.agents.operators import make_operator
from aca_gym.agents.wrappers import ActionRepeat, EndOnIntervention
from aca_gym.shields import ACAShield


def _env(**kwargs):
    return gym.make("ACARoom-v0", **kwargs)


@pytest.mark.parametrize(
    "inner, says",
    [
        (lambda e: ActionRepeat(e, 3), "ActionRepeat"),
        (lambda e: StickyAction(e, 0.5, (1, 10)), "holds or repeats"),
        (lambda e: RepeatAction(e, 2), "holds or repeats"),
        (lambda e: MaxAndSkipObservation(e, 2), "holds or repeats"),
        (lambda e: RescaleAction(e, -2.0, 2.0), "changes the command"),
        (lambda e: TransformAction(e, lambda a: 2 * a, e.action_space), "changes the command"),
    ],
)
def test_an_inner_wrapper_that_holds_or_changes_the_command_is_refused_by_name(inner, says):
    env = inner(_env())
    with pytest.raises(ValueError, match=rf"ACAShield cannot sit outside {type(env).__name__}.*{says}|{says}"):
        ACAShield(env)
    with pytest.raises(ValueError, match=rf"put {type(env).__name__} outside the shield"):
        ACAShield(env)


class _Logger(gym.Wrapper):
    """A user's wrapper that overrides step: unknown to the shield."""

    def step(self, action):
        return self.env.step(action)


class _DeclaredLogger(_Logger):
    shield_transparent = True


class _UserObservation(gym.ObservationWrapper):
    def observation(self, observation):
        return observation


class _UserObservationWithStep(_UserObservation):
    def step(self, action):
        return self.env.step(np.zeros(3))  # does more than transform the observation


def test_an_unknown_wrapper_is_refused_until_its_class_declares_itself_transparent():
    with pytest.raises(ValueError, match="_Logger.*shield_transparent = True"):
        ACAShield(_Logger(_env()))
    with pytest.raises(ValueError, match="_UserObservationWithStep"):
        ACAShield(_UserObservationWithStep(_env()))
    ACAShield(_DeclaredLogger(_env()))
    ACAShield(_UserObservation(_env()))


@pytest.mark.parametrize(
    "inner", [ClipAction, RecordEpisodeStatistics, TimeAwareObservation, Monitor, lambda e: ACAShield(e)]
)
def test_transparent_wrappers_are_accepted_inside(inner):
    env = ACAShield(inner(_env()))
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
    assert "shield" in info


def test_autoreset_over_an_env_without_reset_count_is_refused():
    with pytest.raises(ValueError, match="Autoreset.*no reset_count"):
        ACAShield(Autoreset(StubRoomEnv()))
    ACAShield(StubRoomEnv(), model=TRUE_MODEL)  # the stub itself is fine


def test_an_inner_autoreset_makes_the_shield_read_the_new_room():
    """``cluttered`` draws a new room on each reset: behind an inner Autoreset the shield must fly the new one."""
    env = ACAShield(Autoreset(_env(scenario="cluttered", max_episode_steps=20)))
    env.reset(seed=3)
    base = env.unwrapped
    first = base.obstacle_facets(0.0).copy()
    for _ in range(21):  # 20 steps, then the step on which Autoreset resets
        env.step(np.zeros(3, dtype=np.float32))
    assert base.reset_count == 2
    now = base.obstacle_facets(0.0)
    assert now.shape != first.shape or not np.array_equal(now, first)  # the room changed
    np.testing.assert_array_equal(env.filter.facets.surface, now)  # and the shield flies it


def test_reckless_flights_behind_an_inner_autoreset_do_not_collide():
    """12 episodes of 8 s in ``cluttered`` (a new room each), the beeline through whatever is in between."""
    env = ACAShield(Autoreset(_env(scenario="cluttered", max_episode_steps=400)))
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    collisions = episodes = 0
    operator = make_operator("reckless-beeline", base.room, base.command_limits, seed=0)
    while episodes < 12:
        action, _ = operator.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        collisions += bool(info["collision"])
        if terminated or truncated:
            episodes += 1
            obs, _, _, _, info = env.step(action)  # the Autoreset step: the action is ignored, a new room
            operator = make_operator("reckless-beeline", base.room, base.command_limits, seed=episodes)
    assert collisions == 0


@pytest.mark.parametrize("outer", [lambda e: ActionRepeat(e, 5), lambda e: StickyAction(e, 0.5, (1, 10)), Autoreset])
def test_the_refused_wrappers_work_outside_the_shield(outer):
    env = outer(ACAShield(_env()))
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))


def test_the_project_wrappers_pass_gymnasiums_checker_and_rebuild_from_their_spec():
    for env in (
        ACAShield(_env()),
        ActionRepeat(ACAShield(_env()), 2),
        EndOnIntervention(ACAShield(_env())),
        ACAShield(_env(), tau=1.5, margin=0.1),
    ):
        check_env(env, skip_render_check=True)
        rebuilt = gym.make(env.spec)
        assert [type(w).__name__ for w in _chain(rebuilt)] == [type(w).__name__ for w in _chain(env)]
        rebuilt.close()
        env.close()
    shield = gym.make(ACAShield(_env(), tau=1.5).spec)
    assert shield.config.tau == 1.5


def _chain(env):
    out = []
    while isinstance(env, gym.Wrapper):
        out.append(env)
        env = env.env
    return out


@pytest.mark.parametrize("vectorization_mode", ["sync", "async"])
def test_make_vec_with_the_shield_as_a_wrapper_shields_every_sub_env(vectorization_mode):
    vec = gym.make_vec(
        "ACARoom-v0", num_envs=2, vectorization_mode=vectorization_mode, wrappers=[ACAShield], max_episode_steps=60
    )
    try:
        vec.reset(seed=0)
        for _ in range(70):  # through one autoreset of each sub-env
            _, _, _, _, infos = vec.step(np.tile([0.0, 0.0, 1.0], (2, 1)).astype(np.float32))
            assert not np.any(infos["collision"])
        assert "shield" in infos
    finally:
        vec.close()


class _ClipThenReplace(ClipAction):
    """A subclass of a transparent wrapper that changes the command: no longer transparent."""

    def action(self, action):
        return np.array([0.0, 0.0, 1.0], dtype=np.float32)


class _HoldingTimeLimit(gym.wrappers.TimeLimit):
    def step(self, action):
        for _ in range(5):
            out = super().step(action)
        return out


class _ResetOnly(gym.Wrapper):
    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options={"position": [1.0, 2.5, 1.5]})


class _Forwarder(gym.Env):
    """No gymnasium.Wrapper, but it forwards unwrapped: the shield cannot see what it does."""

    def __init__(self, env):
        self.inner = env
        self.action_space, self.observation_space = env.action_space, env.observation_space

    @property
    def unwrapped(self):
        return self.inner.unwrapped


def test_subclasses_that_override_step_or_action_are_refused_and_reset_only_wrappers_pass():
    with pytest.raises(ValueError, match="_ClipThenReplace.*changes the command"):
        ACAShield(_ClipThenReplace(_env()))
    with pytest.raises(ValueError, match="_HoldingTimeLimit"):
        ACAShield(_HoldingTimeLimit(_env(), 100))
    env = ACAShield(_ResetOnly(_env()))
    env.reset(seed=0)
    np.testing.assert_allclose(env.unwrapped.state[:3], [1.0, 2.5, 1.5])


def test_a_layer_that_is_no_wrapper_is_refused():
    with pytest.raises(ValueError, match="cannot see through _Forwarder"):
        ACAShield(_Forwarder(_env()))


def test_a_reset_of_the_env_beneath_the_shield_makes_it_read_the_new_room():
    env = ACAShield(_env(scenario="cluttered"))
    env.reset(seed=1)
    env.step(np.zeros(3, dtype=np.float32))
    first = env.filter.facets.surface.copy()
    env.unwrapped.reset(seed=2)  # behind the shield's back
    env.step(np.zeros(3, dtype=np.float32))
    now = env.unwrapped.obstacle_facets(0.0)
    assert now.shape != first.shape or not np.array_equal(now, first)
    np.testing.assert_array_equal(env.filter.facets.surface, now)
