"""Hypothesis fuzz tests over the public API (docs/api.md).

Every case either works or raises ValueError/TypeError whose message names the field; none crashes
PyBullet, hangs, or yields a non-finite observation.  Seeded (``derandomize=True``) so CI is deterministic.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.cli import main as cli_main
from aca_gym.shields import ACAShield


def _fuzz(max_examples: int) -> settings:
    """Deterministic settings: derandomized, no example database, no deadline."""
    return settings(
        max_examples=max_examples,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


WEIRD_FLOATS = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320, -0.0, 0.0, -1.0, 1e6])
ANY_FLOAT = st.one_of(WEIRD_FLOATS, st.floats(-10, 10, allow_nan=False))
JUNK = st.sampled_from([None, "x", "", True, False, [], {}, object(), b"1", 1j])


def _vec(n: int) -> st.SearchStrategy:
    """Lists near length n of weird or ordinary floats, plus junk."""
    return st.one_of(
        st.lists(ANY_FLOAT, min_size=n, max_size=n),
        st.lists(ANY_FLOAT, min_size=0, max_size=n + 2),
        st.lists(st.floats(-3, 3), min_size=n, max_size=n).map(lambda v: np.array(v).reshape(-1, 1)),
        JUNK,
    )


def _names_field(err: Exception, *fields: str) -> bool:
    msg = str(err).lower()
    return any(f.lower() in msg for f in fields)


def _assert_finite_obs(obs: np.ndarray, info: dict) -> None:
    assert np.all(np.isfinite(obs)), obs
    assert np.all(np.isfinite(info["true_state"])), info["true_state"]


@pytest.fixture(scope="module")
def env():
    e = gym.make("ACARoom-v0")
    e.reset(seed=0)
    yield e
    e.close()


def _float32(values: list[float]) -> np.ndarray:
    """float32 array; a huge float64 becomes inf, as a caller's own cast would make it."""
    with np.errstate(over="ignore"):
        return np.array(values, dtype=np.float32)


ACTIONS = st.one_of(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3).map(np.array),
    st.lists(ANY_FLOAT, min_size=3, max_size=3).map(lambda v: np.array(v, dtype=np.float64)),
    st.lists(ANY_FLOAT, min_size=3, max_size=3).map(_float32),
    st.lists(st.floats(-1, 1), min_size=0, max_size=6).map(np.array),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.booleans(), min_size=3, max_size=3).map(np.array),
    st.lists(st.integers(-2, 2), min_size=3, max_size=3).map(np.array),
    st.just(np.zeros((3, 1))),
    st.just(np.zeros((1, 3))),
    st.just(np.array(["a", "b", "c"])),
    ANY_FLOAT,
    JUNK,
)


@_fuzz(300)
@given(action=ACTIONS)
def test_fuzz_actions(env, action) -> None:
    try:
        obs, _, terminated, truncated, info = env.step(action)
    except (ValueError, TypeError) as err:
        assert _names_field(err, "action"), err
    else:
        _assert_finite_obs(obs, info)
        if terminated or truncated:
            env.reset(seed=1)


RESET_OPTIONS = st.one_of(
    st.fixed_dictionaries(
        {},
        optional={"position": _vec(3), "velocity": _vec(3), "goal": _vec(3)},
    ),
    st.dictionaries(st.sampled_from(["position", "velocity", "goal", "pos", "attitude", "seed", ""]), _vec(3)),
    st.just(None),
    JUNK,
)


@_fuzz(200)
@given(options=RESET_OPTIONS, seed=st.one_of(st.integers(0, 2**31), st.none()))
def test_fuzz_reset_options(env, options, seed) -> None:
    try:
        obs, info = env.reset(seed=seed, options=options)
    except (ValueError, TypeError) as err:
        assert _names_field(err, "options", "position", "velocity", "goal", "pos", "attitude", "seed"), err
        env.reset(seed=0)
        return
    _assert_finite_obs(obs, info)
    obs, _, _, _, info = env.step(np.zeros(3))
    _assert_finite_obs(obs, info)
    env.reset(seed=0)


BOX = st.fixed_dictionaries(
    {"center": _vec(3), "half_extents": _vec(3)},
    optional={"yaw": ANY_FLOAT, "colour": st.just([1, 0, 0])},
)
SANE_BOX = st.fixed_dictionaries(
    {
        "center": st.lists(st.floats(-1, 7), min_size=3, max_size=3),
        "half_extents": st.lists(st.floats(0, 3), min_size=3, max_size=3),
    },
    optional={"yaw": st.floats(-7, 7)},
)
ROOMS = st.one_of(
    st.fixed_dictionaries(
        {
            "size": st.one_of(st.lists(st.floats(0.5, 12), min_size=3, max_size=3), _vec(3)),
            "obstacles": st.lists(st.one_of(SANE_BOX, SANE_BOX, BOX), max_size=4),
        },
        optional={"walls": st.just(True)},
    ),
    st.dictionaries(st.sampled_from(["size", "obstacles", "boxes"]), st.one_of(_vec(3), st.lists(BOX, max_size=2))),
    JUNK,
)
ROOM_FIELDS = (
    "room",  # also matches RoomConfig
    "size",
    "obstacles",
    "center",
    "half_extents",
    "yaw",
    "boxes",
    "walls",
    "colour",
    "free",
)


@_fuzz(60)
@given(room=ROOMS, seed=st.integers(0, 1000))
def test_fuzz_room_specs(room, seed) -> None:
    try:
        e = gym.make("ACARoom-v0", room=room)
    except (ValueError, TypeError) as err:
        assert _names_field(err, *ROOM_FIELDS), err
        return
    try:
        try:
            obs, info = e.reset(seed=seed)
        except (ValueError, TypeError) as err:  # e.g. no free space to spawn in
            assert _names_field(err, *ROOM_FIELDS, "spawn", "position", "goal"), err
            return
        _assert_finite_obs(obs, info)
        for _ in range(3):
            obs, _, terminated, _, info = e.step(np.array([0.5, 0.2, -0.3]))
            _assert_finite_obs(obs, info)
            assert math.isfinite(info["clearance"])
            if terminated:
                break
    finally:
        e.close()


def _one_bad(good: dict[str, st.SearchStrategy], bad: dict[str, st.SearchStrategy]) -> st.SearchStrategy:
    """``(kwargs, bad_key)``: a subset of valid settings, and half the time one key set to a bad value.

    ``bad_key`` is None when every value is valid.
    """

    @st.composite
    def draw(data):
        kwargs = data(st.fixed_dictionaries({}, optional=good))
        if not data(st.booleans()):
            return kwargs, None
        key = data(st.sampled_from(sorted(bad)))
        kwargs[key] = data(bad[key])
        return kwargs, key

    return draw()


_BAD_POSITIVE = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1.0, -1e308, 0.0, "x", [1.0]])
SHIELD_KW = _one_bad(
    good={
        "tau": st.floats(0.05, 10),
        "margin": st.floats(0, 0.3),
        "R": st.sampled_from([np.ones(3), [1.0, 2.0, 3.0], np.eye(3) * 2]),
        "constraint_time": st.sampled_from(["deepest", "tau"]),
        "max_constraints": st.integers(1, 12),
        "return_paths": st.booleans(),
        "intervention_penalty": st.floats(0, 10),
        "config": st.sampled_from(["default", "paper", "stop"]),
        "sensitivities": st.sampled_from(["forward", "central"]),
    },
    bad={
        "tau": st.one_of(_BAD_POSITIVE, st.sampled_from([10.5, 1e9])),
        "margin": st.sampled_from([-0.1, 1.5, math.nan, math.inf, "m", [0.1]]),
        "R": st.one_of(
            st.sampled_from([np.eye(3) * -1, np.ones((3, 3)), np.zeros(3), np.ones(2), np.full(3, np.nan), "R"]),
            st.lists(WEIRD_FLOATS, min_size=3, max_size=3).filter(lambda v: not all(0 < x < 1e300 for x in v)),
        ),
        "constraint_time": st.sampled_from(["x", 1, "TAU "]),
        "max_constraints": st.sampled_from([0, -2, 13, 2.5, math.nan, "3", True]),
        "return_paths": st.sampled_from(["yes", 2, 0.5]),
        "intervention_penalty": st.one_of(st.sampled_from([-1.0, math.nan, math.inf, "1"])),
        "config": st.sampled_from(["nope", "/no/such.yaml", 3]),
        "sensitivities": st.sampled_from(["back", 0]),
        "perception": st.sampled_from(["psychic", 1, "sensed"]),  # sensed: this env has no sensor
        "step": st.one_of(_BAD_POSITIVE),
        "fd_step": st.one_of(_BAD_POSITIVE),
        "bogus_field": st.just(1.0),
    },
)
# A file path or bundled name that does not exist is named as the config it was given as.
_ALIASES = {"perception": ("perception", "sensor"), "config": ("config", "shieldconfig", "nope", "no/such")}


def _assert_names(err: Exception, key: str) -> None:
    assert _names_field(err, *_ALIASES.get(key, (key,))), (key, err)


@_fuzz(150)
@given(case=SHIELD_KW)
def test_fuzz_shield_parameters(env, case) -> None:
    kw, bad = case
    try:
        shielded = ACAShield(env, **kw)
        obs, info = shielded.reset(seed=3)
    except (ValueError, TypeError) as err:
        assert bad is not None, (kw, err)
        _assert_names(err, bad)
        return
    assert bad is None, f"{bad}={kw[bad]!r} accepted"
    _assert_finite_obs(obs, info)
    for _ in range(2):
        obs, _, _, _, info = shielded.step(np.array([1.0, 1.0, 1.0]))
        _assert_finite_obs(obs, info)
        assert np.all(np.isfinite(info["shield"]["delta_u"]))


DISTURBANCES = _one_bad(
    good={
        "wind": st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
        "gust": st.floats(0, 0.2),
        "gust_period": st.floats(0.1, 3),
        "latency_steps": st.integers(0, 5),
        "state_noise": st.one_of(st.floats(0, 0.05), st.lists(st.floats(0, 0.05), min_size=4, max_size=4)),
        "mass_scale": st.floats(0.8, 1.2),
        "drag_scale": st.floats(0.8, 1.2),
        "thrust_scale": st.floats(0.8, 1.2),
        "motor_failure": st.floats(0, 0.3),
        "failed_rotor": st.integers(0, 3),
    },
    bad={
        "wind": st.one_of(
            st.lists(WEIRD_FLOATS.filter(lambda x: abs(x) > 1e5 or x != x), min_size=3, max_size=3),
            st.sampled_from([[1.0], [0, 0, 0, 0], "w", np.zeros((3, 1))]),
        ),
        "gust": st.one_of(st.sampled_from([-1.0, math.nan, math.inf, 1e308, "g", [1.0]])),
        "gust_period": _BAD_POSITIVE,
        "latency_steps": st.sampled_from([-1, 2.5, math.nan, "2", 10**9]),
        "state_noise": st.sampled_from([-0.1, math.nan, math.inf, [0.1] * 5, [-1.0] * 4, "n"]),
        "mass_scale": _BAD_POSITIVE,
        "drag_scale": st.one_of(st.sampled_from([-1.0, math.nan, math.inf, "d"])),
        "thrust_scale": _BAD_POSITIVE,
        "motor_failure": st.sampled_from([-0.1, 1.5, math.nan, math.inf, "m"]),
        "failed_rotor": st.sampled_from([-1, 4, 1.5, "0", math.nan]),
        "typo_key": st.just(0.0),
    },
)


@_fuzz(60)
@given(case=DISTURBANCES)
def test_fuzz_disturbances(case) -> None:
    dist, bad = case
    try:
        e = gym.make("ACARoom-v0", disturbances=dist)
    except (ValueError, TypeError) as err:
        assert bad is not None, (dist, err)
        _assert_names(err, bad)
        return
    assert bad is None, f"{bad}={dist[bad]!r} accepted"
    try:
        obs, info = e.reset(seed=5)
        _assert_finite_obs(obs, info)
        for _ in range(3):
            obs, _, terminated, _, info = e.step(np.array([0.2, -0.1, 0.1]))
            _assert_finite_obs(obs, info)
            if terminated:
                break
    finally:
        e.close()


@_fuzz(10)
@given(dist=JUNK.filter(lambda x: x is not None and x != {}))
def test_fuzz_disturbances_not_a_mapping(dist) -> None:
    with pytest.raises((ValueError, TypeError), match="(?i)disturbance"):
        gym.make("ACARoom-v0", disturbances=dist)


_SENSOR_GOOD = {
    "caster": st.sampled_from(["exact", "pybullet"]),
    "rate_hz": st.floats(1, 50),
    "max_range": st.floats(0.5, 8),
    "noise_std": st.floats(0, 0.05),
    "dropout": st.floats(0, 0.5),
}
_SENSOR_KIND_GOOD = {
    "lidar": {"beams": st.integers(1, 16), "rows": st.integers(1, 4)},
    "depth": {"width": st.integers(1, 8), "height": st.integers(1, 6), "fov": st.floats(0.1, 3)},
}
SENSORS = st.sampled_from(["lidar", "depth"]).flatmap(lambda kind: st.tuples(st.just(kind), _sensor_case(kind)))


def _sensor_case(kind: str) -> st.SearchStrategy:
    return _one_bad(good={**_SENSOR_GOOD, **_SENSOR_KIND_GOOD[kind]}, bad=_SENSOR_BAD)


_SENSOR_BAD = {
    "kind": st.sampled_from(["sonar", 1, ""]),
    "caster": st.sampled_from(["magic", 0]),
    "rate_hz": _BAD_POSITIVE,
    "max_range": _BAD_POSITIVE,
    "noise_std": st.sampled_from([-0.1, math.nan, math.inf, "n"]),
    "dropout": st.sampled_from([-0.1, 1.5, math.nan, "d"]),
    "beams": st.sampled_from([0, -1, 5000, 2.5, "8"]),
    "rows": st.sampled_from([0, 300, 1.5]),
    "elevation": st.sampled_from([[0.5, -0.5], [math.nan, 0.1], [-2.0, 2.0], "e"]),
    "width": st.sampled_from([0, 2000, 0.5]),
    "height": st.sampled_from([-1, 2000]),
    "fov": _BAD_POSITIVE,
    "unknown": st.just(1),
}


@_fuzz(50)
@given(case=SENSORS, observation_sensor=st.booleans())
def test_fuzz_sensor_configs(case, observation_sensor) -> None:
    kind, (sensor, bad) = case
    sensor = {"kind": kind, **sensor}
    try:
        e = gym.make("ACARoom-v0", sensor=sensor, observation_sensor=observation_sensor)
    except (ValueError, TypeError) as err:
        assert bad is not None, (sensor, err)
        _assert_names(err, bad)
        return
    assert bad is None, f"{bad}={sensor[bad]!r} accepted"
    try:
        obs, info = e.reset(seed=7)
        _assert_finite_obs(obs, info)
        for _ in range(2):
            obs, _, _, _, info = e.step(np.zeros(3))
            _assert_finite_obs(obs, info)
            ranges, max_range = info["sensor"]["ranges"], info["sensor"]["max_range"]
            assert np.all(np.isnan(ranges) | ((ranges >= 0) & (ranges <= max_range + 1e-9)))
    finally:
        e.close()


@_fuzz(15)
@given(
    sensor=st.sampled_from(["radar", "", "/no/such/sensor.yaml", 3, True, ["lidar"]]),
    observation_sensor=st.sampled_from([1, "yes", None, 2.0]),
)
def test_fuzz_sensor_names_and_flag(sensor, observation_sensor) -> None:
    with pytest.raises((ValueError, TypeError), match="(?i)sensor"):
        gym.make("ACARoom-v0", sensor=sensor, observation_sensor=observation_sensor)


EPISODES = st.sampled_from(["0", "-1", "1", "nan", "inf", "abc", "", "2.5", "1e3"])
SECONDS = st.sampled_from(["0", "-1", "0.1", "nan", "inf", "-inf", "1e309", "abc", ""])
NUMBERS = st.sampled_from(["0", "-1", "1", "nan", "inf", "1e309", "abc", "", "2.5", "99999999999999999999"])
PATHS = st.sampled_from(["/no/such/dir/out.json", "/dev/null/x.json", "", "configs", "/proc/version"])


def _evaluate_argv(t: tuple) -> list[str]:
    cmd, policy, episodes, seconds, seed, tau, json_path, config, scenario = t
    argv = [cmd, "--policy", policy, "--episodes", episodes, "--episode-seconds", seconds, "--seed", seed]
    for flag, value in (("--tau", tau), ("--json", json_path), ("--config", config), ("--scenario", scenario)):
        if value is not None:
            argv += [flag, value]
    return argv


CLI_ARGV = st.one_of(
    st.just(["policies"]),
    st.tuples(
        st.sampled_from(["evaluate", "rollout"]),
        st.sampled_from(["hover", "nope", "/no/such.zip", ""]),
        EPISODES,
        SECONDS,
        NUMBERS,
        st.one_of(st.none(), NUMBERS),
        st.one_of(st.none(), PATHS),
        st.one_of(st.none(), st.sampled_from(["default", "nope", "/no/such.yaml", "paper"])),
        st.one_of(st.none(), st.sampled_from(["default", "nope", "cluttered", "/no/such.yaml"])),
    ).map(_evaluate_argv),
    PATHS.map(lambda p: ["replay", p]),
    st.lists(st.sampled_from(["--x", "evaluate", "--episodes", "-1", "bogus", "--help-me", "="]), max_size=4),
)


@_fuzz(60)
@given(argv=CLI_ARGV)
def test_fuzz_cli_arguments(argv, capsys) -> None:
    """At most one episode of 0.1 s can pass validation, so no case runs for long."""
    try:
        rc = cli_main(argv)
    except SystemExit as exc:  # argparse exits on its own for a bad subcommand
        rc = exc.code
    assert rc in (0, 2), (argv, rc)
    err = capsys.readouterr().err
    assert "Traceback" not in err, (argv, err)


# Minimal failing examples the fuzz found, kept as explicit regressions.


def test_reset_velocity_beyond_speed_bound_is_rejected(env) -> None:
    """``options["velocity"] = 1e308`` used to be accepted and produced a NaN observation."""
    with pytest.raises(ValueError, match=r"options\['velocity'\].*speed_bound"):
        env.reset(seed=0, options={"velocity": [1e308, 1e308, 1e308]})
    bound = env.unwrapped.speed_bound
    obs, info = env.reset(seed=0, options={"velocity": [bound, -bound, 0.0]})
    _assert_finite_obs(obs, info)


def test_infinite_intervention_penalty_is_rejected(env) -> None:
    """``intervention_penalty = inf`` used to be accepted: the reward became ``0 * inf`` = NaN."""
    with pytest.raises(ValueError, match="intervention_penalty"):
        ACAShield(env, intervention_penalty=math.inf)
