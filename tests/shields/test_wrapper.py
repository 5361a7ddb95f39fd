"""ACAShield as a Gymnasium wrapper on the stub env (no PyBullet): API, pass-through, errors, vec envs."""

import pickle
import sys

import gymnasium
import numpy as np
import pytest
from shield_stub_env import StubRoomEnv, make_stub
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from aca_gym.room import RoomConfig
from aca_gym.shield_config import ModelConfig
from aca_gym.shields import ACAShield, EnvFacets, FixedFacets

MODEL = ModelConfig(vehicle="stub", k_drag=0.3, k_p1=3.0, k_p2=100.0, k_p3=10.0, k_d=15.0)
KEYS = {
    "delta_u",
    "delta_u_norm",
    "delta_u_cost",
    "intervened",
    "fallback",
    "action",
    "constraints",
    "active_constraints",
    "time_to_collision",
    "episode_interventions",
    "episode_fallbacks",
}


def _shielded(**kwargs):
    return ACAShield(make_stub(), model=MODEL, **kwargs)


def test_pass_through_hands_the_same_action_object_to_the_env():
    env = _shielded()
    env.reset(seed=0, options={"position": [3, 2.5, 1.5]})
    action = np.array([0.1, 0.0, -0.1], dtype=np.float32)
    _, _, _, _, info = env.step(action)
    assert env.unwrapped.last_action is action and info["shield"]["action"] is action
    assert set(info["shield"]) == KEYS
    assert np.array_equal(info["shield"]["delta_u"], np.zeros(3)) and info["shield"]["delta_u_norm"] == 0.0
    assert info["shield"]["time_to_collision"] == np.inf and info["shield"]["constraints"] == 0


def test_intervention_reports_du_in_physical_units_and_applies_it():
    env = _shielded(return_paths=True)
    env.reset(seed=0, options={"position": [5.0, 2.5, 1.5], "velocity": [2.0, 0, 0]})
    action = np.array([0.0, 0.0, 1.0], dtype=np.float32)
    _, _, _, _, info = env.step(action)
    sh = info["shield"]
    assert sh["intervened"] and sh["constraints"] >= 1 and 0 < sh["time_to_collision"] < 1.25
    applied = env.unwrapped.last_action
    assert applied.dtype == np.float32 and np.all(np.abs(applied) <= 1)
    np.testing.assert_allclose(
        applied * env.unwrapped.command_limits, action * env.unwrapped.command_limits + sh["delta_u"], atol=1e-6
    )
    assert sh["delta_u"][2] < 0 and sh["predicted_path"].shape == (64, 3)
    assert sh["delta_u_norm"] == pytest.approx(np.linalg.norm(sh["delta_u"]))


def test_reset_passes_seed_and_options_and_matches_the_unshielded_env():
    plain, shielded = make_stub(), _shielded()
    for kwargs in ({"seed": 3}, {"seed": 4, "options": {"position": [1, 1, 1], "goal": [2, 2, 2]}}):
        o1, _ = plain.reset(**kwargs)
        o2, _ = shielded.reset(**kwargs)
        assert np.array_equal(o1, o2)


def test_facets_are_re_read_on_every_reset():
    env = _shielded()
    env.reset(seed=0)
    assert len(env.filter.facets) == 12
    env.unwrapped.room = env.unwrapped.room.from_dict(
        {"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 1], "half_extents": [0.5, 0.5, 0.5]}]}
    )
    env.reset(seed=0)
    assert len(env.filter.facets) == 24
    np.testing.assert_allclose(env.filter.facets.triangles, env.unwrapped.room.facets(0.3 + env.config.margin))
    np.testing.assert_allclose(env.filter.facets.surface, env.unwrapped.room.facets(0.0))


def test_intervention_penalty_subtracts_lambda_times_cost():
    opts = {"position": [5.0, 2.5, 1.5], "velocity": [2.0, 0, 0]}
    action = np.array([0.0, 0.0, 1.0], dtype=np.float32)
    rewards = []
    for lam in (0.0, 2.5):
        env = _shielded(intervention_penalty=lam)
        env.reset(seed=0, options=opts)
        _, r, _, _, info = env.step(action)
        rewards.append((r, info["shield"]["delta_u_cost"]))
    assert rewards[0][1] > 0
    assert rewards[1][0] == pytest.approx(rewards[0][0] - 2.5 * rewards[0][1])


def test_same_seed_same_episode_bit_for_bit():
    def run():
        env = _shielded()
        obs, _ = env.reset(seed=11, options={"velocity": [2.0, 1.0, 0.0]})
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(100):
            obs, *_ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            out.append(obs)
        return np.array(out)

    assert np.array_equal(run(), run())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"tau": -1.0}, "tau"),
        ({"tau": 20.0}, "tau"),
        ({"margin": -0.1}, "margin"),
        ({"constraint_time": "end"}, "constraint_time"),
        ({"max_constraints": 0}, "max_constraints"),
        ({"R": [1.0, -1.0, 1.0]}, "R"),
        ({"R": [[1, 2, 3]]}, "R"),
        ({"intervention_penalty": -1.0}, "intervention_penalty"),
        ({"step": 0.05}, "step"),
        ({"fallback": "pray"}, "fallback"),
        ({"config": "no_such_shield"}, "available"),
    ],
)
def test_bad_arguments_raise_value_error_naming_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        _shielded(**kwargs)


def test_bad_actions_and_missing_protocol():
    env = _shielded()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        env.step(np.array([0, 0, 1.5], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, dtype=np.float32))
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="finite"):
            env.step(np.array([0.0, bad, 0.0]))
    within = np.array([0.0, 1.0 + 1e-9, -1.0])  # float32 rounding slack is accepted
    assert "shield" in env.step(within)[4]
    env.unwrapped.state[4] = np.nan  # a broken env's state is caught before the filter sees it
    with pytest.raises(ValueError, match="env.unwrapped.state"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(TypeError, match="obstacle_facets"):
        ACAShield(gymnasium.make("CartPole-v1"), model=MODEL)


def test_default_model_comes_from_the_vehicle_name():
    with pytest.raises(ValueError, match="unknown model 'stub'.*aca-gym identify"):
        ACAShield(make_stub())  # no identified model: the error names it, lists the available and says what to do


def _env_fn():
    return ACAShield(make_stub(max_steps=50), model=MODEL)


def test_picklable_and_works_in_dummy_and_subproc_vec_envs():
    env = _env_fn()
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config and len(clone.filter.facets) == 12
    for vec in (DummyVecEnv([_env_fn, _env_fn]), SubprocVecEnv([_env_fn, _env_fn])):
        vec.seed(0)
        vec.reset()
        actions = np.tile(np.array([[0.0, 0.0, 1.0]], dtype=np.float32), (2, 1))
        n_int = 0
        for _ in range(60):
            _, _, _, infos = vec.step(actions)
            n_int += sum(i["shield"]["intervened"] for i in infos)
            assert not any(i["collision"] for i in infos)
        vec.close()
        assert n_int > 0


def test_bundled_configs_default_equals_the_dataclass_and_paper_is_literal():
    from aca_gym.shield_config import ShieldConfig, load_shield_config

    assert load_shield_config("default") == ShieldConfig()
    paper = load_shield_config("paper")
    assert (paper.constraint_time, paper.max_constraints, paper.normal, paper.margin_mode, paper.fallback) == (
        "tau",
        3,
        "facet",
        "offset",
        "last",
    )
    env = _shielded(config="paper", tau=0.75)
    assert env.config.tau == 0.75 and env.config.max_constraints == 3  # keywords override the config


def test_the_shield_package_never_imports_the_env_package():
    import subprocess

    code = (
        "import sys, aca_gym.shields, aca_gym.shields.identify; "
        "bad = [m for m in sys.modules if m.startswith(('aca_gym.envs', 'aca_gym.agents', 'pybullet'))]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


# ------------------------------------------------------------------ obstacle sources
def _wall(x: float) -> np.ndarray:
    """The plane x = ``x`` as two large triangles, normal -x (free space at smaller x)."""
    a, b, c, d = ([x, -50.0, -50.0], [x, -50.0, 50.0], [x, 50.0, 50.0], [x, 50.0, -50.0])
    return np.array([[a, b, c], [a, c, d]])


def _fly_at_x(env, steps=150):
    """Full pitch (+x) from rest at x = 1; the largest x reached (m)."""
    env.reset(seed=0, options={"position": [1.0, 2.5, 1.5], "velocity": [0, 0, 0]})
    top = -np.inf
    for _ in range(steps):
        *_, info = env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))
        top = max(top, info["state"][0])
    return top


def test_a_fixed_facets_source_replaces_the_env_geometry():
    """A virtual wall at x = 3.5 in a 12 m room: the shield stops the sphere at it, and sees nothing else."""
    room = {"size": [12.0, 5.0, 3.0]}
    wall = ACAShield(make_stub(room=room), model=MODEL, obstacles=FixedFacets(_wall(3.5)))
    default = ACAShield(make_stub(room=room), model=MODEL)
    top_wall, top_default = _fly_at_x(wall), _fly_at_x(default)
    assert len(wall.filter.facets) == 2 and len(default.filter.facets) == 12
    assert 3.5 - 0.3 - 0.5 < top_wall < 3.5 - 0.3 + 0.01  # stopped at the wall (sphere radius 0.3 m)
    assert top_default > 5.0  # the env's own room has no wall there
    np.testing.assert_allclose(wall.filter.facets.triangles[:, :, 0], 3.5 - 0.3 - wall.config.margin)


def test_default_source_is_the_env_and_gives_the_same_episode_as_an_explicit_one():
    """ACAShield(env) == ACAShield(env, obstacles=EnvFacets(env)) == the room as a source, bit for bit."""
    room = {"size": [6.0, 5.0, 3.0], "obstacles": [{"center": [3.0, 2.5, 1.2], "half_extents": [0.4, 0.6, 0.5]}]}

    def run(source_of):
        env = make_stub(room=room)
        shield = ACAShield(env, model=MODEL, obstacles=source_of(env))
        shield.reset(seed=5, options={"position": [1.0, 2.5, 1.2], "velocity": [1.5, 0.0, 0.0]})
        rng = np.random.default_rng(5)
        rows = []
        for k in range(200):
            action = np.array([0.0, 0.0, 1.0], dtype=np.float32) if k < 60 else rng.uniform(-1, 1, 3).astype(np.float32)
            *_, info = shield.step(action)
            rows.append(np.concatenate([info["shield"]["delta_u"], info["state"]]))
        return shield, np.array(rows)

    default, ref = run(lambda env: None)
    assert isinstance(default.obstacles, EnvFacets)
    assert np.count_nonzero(ref[:, :3].any(axis=1)) > 10  # the shield acted in this episode
    for source_of in (EnvFacets, lambda env: RoomConfig.coerce(room)):
        assert np.array_equal(run(source_of)[1], ref)


class _CountingSource:
    """A source whose wall moves 1 m closer on every reset."""

    def __init__(self):
        self.resets = 0
        self.calls = []

    def facets(self, inflate):
        self.calls.append(inflate)
        if inflate == 0.0:
            self.resets += 1
        return FixedFacets(_wall(9.0 - self.resets)).facets(inflate)


def test_the_source_is_re_read_on_every_reset_and_the_env_needs_no_obstacle_facets():
    class NoFacets(StubRoomEnv):
        obstacle_facets = property(lambda self: (_ for _ in ()).throw(AttributeError("obstacle_facets")))

    with pytest.raises(TypeError, match="obstacle_facets"):
        ACAShield(NoFacets(), model=MODEL)
    source = _CountingSource()
    env = ACAShield(NoFacets(room={"size": [12.0, 5.0, 3.0]}), model=MODEL, obstacles=source)
    for expected in (8.0, 7.0):
        env.reset(seed=0)
        np.testing.assert_allclose(env.filter.facets.surface[:, :, 0], expected)
    assert source.calls[:2] == [env.filter.detection_inflate, 0.0] and source.resets == 2


class _BadShape:
    def facets(self, inflate):
        return np.zeros((4, 3))


class _Inconsistent:
    def facets(self, inflate):
        return _wall(3.0) if inflate else np.concatenate([_wall(3.0), _wall(4.0)])


class _NotFinite:
    def facets(self, inflate):
        return np.full((2, 3, 3), np.nan)


def test_bad_obstacle_sources_name_obstacles():
    for bad in (object(), _wall(3.0), "room"):
        with pytest.raises(TypeError, match="obstacles"):
            ACAShield(make_stub(), model=MODEL, obstacles=bad)
    for source, match in (
        (_BadShape(), r"obstacles\.facets.*\(F, 3, 3\)"),
        (_Inconsistent(), "obstacles.*same facets"),
        (_NotFinite(), "obstacles.*non-finite"),
    ):
        env = ACAShield(make_stub(), model=MODEL, obstacles=source)
        with pytest.raises(ValueError, match=match):
            env.reset(seed=0)


class _StartAtOne(gymnasium.Wrapper):
    """Every reset starts at rest at x = 1 m (the stub draws its start otherwise)."""

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options={"position": [1.0, 2.5, 1.5], "velocity": [0, 0, 0]})


def _wall_env_fn():
    return ACAShield(
        _StartAtOne(make_stub(max_steps=50, room={"size": [12.0, 5.0, 3.0]})),
        model=MODEL,
        obstacles=FixedFacets(_wall(3.0)),
    )


def test_a_shield_with_a_fixed_source_is_picklable_and_runs_in_a_subproc_vec_env():
    env = _wall_env_fn()
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    assert np.array_equal(clone.obstacles.triangles, env.obstacles.triangles) and len(clone.filter.facets) == 2
    vec = SubprocVecEnv([_wall_env_fn, _wall_env_fn])
    vec.seed(0)
    vec.reset()
    actions = np.tile(np.array([[0.0, 0.0, 1.0]], dtype=np.float32), (2, 1))
    top, n_int = 0.0, 0
    for _ in range(45):
        _, _, _, infos = vec.step(actions)
        top = max(top, *(i["state"][0] for i in infos))
        n_int += sum(i["shield"]["intervened"] for i in infos)
    vec.close()
    assert n_int > 0 and 1.0 < top < 3.0 - 0.3 + 0.01  # the room wall is at 12 m: only the source acts
