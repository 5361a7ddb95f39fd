"""Hypothesis fuzz tests over the public API (docs/api.md).

Every case either works or raises ValueError/TypeError whose message names the field; none crashes
PyBullet, hangs, or yields a non-finite observation.  Seeded (``derandomize=True``) so CI is deterministic.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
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


@pytest.mark.filterwarnings("error::RuntimeWarning")
@_fuzz(500)
@given(action=ACTIONS)
def test_fuzz_actions(env, action) -> None:
    try:
        obs, _, terminated, truncated, info = env.step(action)
    except (ValueError, TypeError) as err:
        event("rejected")
        assert _names_field(err, "action"), err
    else:
        event("stepped")
        _assert_finite_obs(obs, info)
        if terminated or truncated:
            env.reset(seed=1)


@pytest.fixture(scope="module")
def shielded_env():
    e = ACAShield(gym.make("ACARoom-v0", sensor="lidar"), perception="sensed")
    e.reset(seed=0)
    yield e
    e.close()


@_fuzz(200)
@given(action=ACTIONS)
def test_fuzz_shielded_actions(shielded_env, action) -> None:
    """The shield (here on its own sensed map) takes the env's actions and rejects the same bad ones."""
    try:
        obs, _, terminated, truncated, info = shielded_env.step(action)
    except (ValueError, TypeError) as err:
        event("rejected")
        assert _names_field(err, "action"), err
        return
    event("stepped")
    _assert_finite_obs(obs, info)
    applied = np.asarray(info["shield"]["action"], dtype=float)
    assert applied.shape == (3,) and np.all(np.abs(applied) <= 1 + 1e-6), applied
    if terminated or truncated:
        shielded_env.reset(seed=2)


RESET_OPTIONS = st.one_of(
    st.fixed_dictionaries(
        {},
        optional={"position": _vec(3), "velocity": _vec(3), "goal": _vec(3)},
    ),
    st.dictionaries(st.sampled_from(["position", "velocity", "goal", "pos", "attitude", "seed", ""]), _vec(3)),
    st.just(None),
    JUNK,
)


@pytest.mark.filterwarnings("error::RuntimeWarning")
@_fuzz(300)
@given(options=RESET_OPTIONS, seed=st.one_of(st.integers(0, 2**31), st.none()))
def test_fuzz_reset_options(env, options, seed) -> None:
    try:
        obs, info = env.reset(seed=seed, options=options)
    except (ValueError, TypeError) as err:
        event("rejected")
        assert _names_field(err, "options", "position", "velocity", "goal", "pos", "attitude", "seed"), err
        env.reset(seed=0)
        return
    event("reset")
    _assert_finite_obs(obs, info)
    obs, _, _, _, info = env.step(np.zeros(3))
    _assert_finite_obs(obs, info)
    env.reset(seed=0)


@st.composite
def _box_inside(draw, size: list[float]) -> dict:
    """A box that lies inside a room of ``size`` (m): flush with a wall, thin, or anywhere."""
    c = [draw(st.floats(0.05, 0.95)) * L for L in size]
    h = [draw(st.floats(0.01, 1.0)) * min(ci, L - ci) for ci, L in zip(c, size, strict=True)]
    return {"center": c, "half_extents": h, "yaw": 0.0}


_BAD_BOX = st.one_of(
    st.just({"center": [-5.0, 1.0, 1.0], "half_extents": [0.5, 0.5, 0.5]}),  # outside
    st.just({"center": [1.0, 1.0, 1.0], "half_extents": [0.0, 0.5, 0.5]}),  # zero extent
    st.just({"center": [1.0, 1.0, 1.0], "half_extents": [-0.1, 0.5, 0.5]}),
    st.just({"center": [1.0, 1.0, 1.0], "half_extents": [0.2, 0.2, 0.2], "yaw": 4.0}),  # yaw out of range
    st.just({"center": [0.1, 0.1, 0.1], "half_extents": [0.3, 0.3, 0.3], "yaw": 0.7}),  # yawed through a wall
    st.just({"center": [1.0, 1.0], "half_extents": [0.2, 0.2, 0.2]}),
    st.just({"centre": [1.0, 1.0, 1.0], "half_extents": [0.2, 0.2, 0.2]}),
    st.just({"half_extents": [0.2, 0.2, 0.2]}),
    st.lists(WEIRD_FLOATS, min_size=3, max_size=3).map(lambda c: {"center": c, "half_extents": [0.1, 0.1, 0.1]}),
    JUNK,
)


@st.composite
def _room_case(draw) -> tuple[object, str | None]:
    """``(room, bad)``: a valid room (boxes inside it, overlapping or touching as drawn), or one with a bad part."""
    size = draw(st.lists(st.one_of(st.floats(0.5, 12), st.floats(2, 8)), min_size=3, max_size=3))
    boxes = draw(st.lists(_box_inside(size), max_size=4))
    room = {"size": size, "obstacles": boxes}
    mutation = draw(st.sampled_from([None, None, "size", "obstacles", "key", "room"]))
    if mutation == "size":
        room["size"] = draw(
            st.one_of(
                st.lists(st.sampled_from([0.0, -1.0, 0.4, 101.0, math.nan, math.inf, 1e308]), min_size=3, max_size=3),
                st.sampled_from([[5.0, 5.0], [5.0] * 4, "big", 5.0, None]),
            )
        )
    elif mutation == "obstacles":
        room["obstacles"] = [*boxes, draw(_BAD_BOX)]
        draw(st.randoms()).shuffle(room["obstacles"])
    elif mutation == "key":
        room["walls"] = True
    elif mutation == "room":
        room = draw(JUNK.filter(lambda x: x is not None and not (isinstance(x, dict) and not x)))  # {}: the default
    return room, mutation


ROOM_FIELDS = ("room", "size", "obstacles", "center", "half_extents", "yaw", "walls", "centre")  # room: RoomConfig


@_fuzz(200)
@given(case=_room_case(), seed=st.integers(0, 1000))
def test_fuzz_room_specs(case, seed) -> None:
    room, bad = case
    try:
        e = gym.make("ACARoom-v0", room=room)
    except (ValueError, TypeError) as err:
        event(f"rejected {bad}")
        if bad is None:  # valid, but too small or too full for the vehicle to start in
            assert "ScenarioConfig.start_region" in str(err), (room, err)
            return
        assert _names_field(err, *ROOM_FIELDS), err
        return
    assert bad is None, f"{bad} accepted: {room!r}"
    try:
        try:
            obs, info = e.reset(seed=seed)
        except ValueError as err:  # a room too small or too full to spawn in
            event("no free start")
            assert "min_goal_distance" in str(err), err
            return
        event("flew")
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
        # stop needs tau >= its stop_ttc (1 s); the default method accepts tau in [1.25, 5] s, margin [0.05, 0.3] m
        "tau": st.floats(1.25, 5.0),
        "margin": st.floats(0.05, 0.3),
        "R": st.sampled_from([np.ones(3), [1.0, 2.0, 3.0], np.eye(3) * 2]),
        "constraint_time": st.sampled_from(["deepest", "tau"]),
        "max_constraints": st.integers(1, 12),
        "return_paths": st.booleans(),
        "horizon_per_half_rise": st.floats(0, 8),  # x 0.15 s (the tilt's half rise) <= the least tau drawn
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
        "horizon_per_half_rise": st.sampled_from([-1.0, math.nan, math.inf, 10.5, "2"]),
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


@_fuzz(300)
@given(case=SHIELD_KW)
def test_fuzz_shield_parameters(env, case) -> None:
    kw, bad = case
    try:
        shielded = ACAShield(env, **kw)
        obs, info = shielded.reset(seed=3)
    except (ValueError, TypeError) as err:
        event(f"rejected {bad}")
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


@_fuzz(200)
@given(case=DISTURBANCES)
def test_fuzz_disturbances(case) -> None:
    dist, bad = case
    try:
        e = gym.make("ACARoom-v0", disturbances=dist)
    except (ValueError, TypeError) as err:
        event(f"rejected {bad}")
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


@_fuzz(150)
@given(case=SENSORS, observation_sensor=st.booleans())
def test_fuzz_sensor_configs(case, observation_sensor) -> None:
    kind, (sensor, bad) = case
    sensor = {"kind": kind, **sensor}
    try:
        e = gym.make("ACARoom-v0", sensor=sensor, observation_sensor=observation_sensor)
    except (ValueError, TypeError) as err:
        event(f"rejected {bad}")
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


_CLI_GOOD = {
    "--episodes": st.just("1"),
    "--episode-seconds": st.sampled_from(["0.02", "0.1"]),
    "--seed": st.sampled_from(["0", "7", "2147483647"]),
    "--tau": st.sampled_from(["1.25", "2"]),
    "--config": st.sampled_from(["default", "paper"]),
    "--scenario": st.sampled_from(["default", "cluttered", "paper_edge"]),
}
_CLI_BAD = {
    "--policy": st.sampled_from(["nope", "/no/such.zip", "", "PATH.zip"]),
    "--episodes": st.sampled_from(["0", "-1", "nan", "inf", "abc", "", "2.5", "1e3"]),
    "--episode-seconds": st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e309", "abc", ""]),
    "--seed": st.sampled_from(["-1", "nan", "1.5", "abc", "99999999999999999999999"]),
    "--tau": st.sampled_from(["0", "-1", "nan", "inf", "11", "abc"]),
    "--config": st.sampled_from(["nope", "/no/such.yaml", ""]),
    "--scenario": st.sampled_from(["nope", "/no/such.yaml", ""]),
    "--json": st.sampled_from(["/no/such/dir/out.json", "/dev/null/x.json", "", "configs", "/proc/version"]),
}

_ROLLOUT_FLAGS = {
    "--policy",
    "--episodes",
    "--episode-seconds",
    "--seed",
    "--scenario",
}


@st.composite
def _cli_case(draw) -> tuple[list[str], str | None]:
    """``(argv, bad)``: an ``evaluate`` or ``rollout`` of at most one 0.1 s episode, with at most one bad flag."""
    command = draw(st.sampled_from(["evaluate", "rollout"]))
    flags = {"--policy": draw(st.sampled_from(["hover", "random", "reckless-wall"])), "--episodes": "1"}
    flags["--episode-seconds"] = "0.1"
    known = _ROLLOUT_FLAGS if command == "rollout" else set(_CLI_BAD)
    flags.update(draw(st.fixed_dictionaries({}, optional={k: v for k, v in _CLI_GOOD.items() if k in known})))
    bad = draw(st.one_of(st.none(), st.sampled_from(sorted(known))))
    if bad is not None:
        flags[bad] = draw(_CLI_BAD[bad])
    argv = [command] + [x for kv in flags.items() for x in kv]
    if command == "evaluate":
        return [*argv, "--no-progress"], bad
    return [*argv, *(["--shield"] if draw(st.booleans()) else [])], bad


def _run_cli(argv: list[str]) -> int:
    try:
        return cli_main(argv)
    except SystemExit as exc:  # argparse exits on its own for a bad subcommand
        return exc.code


@_fuzz(80)
@given(case=_cli_case())
def test_fuzz_cli_evaluate_and_rollout(case, capsys) -> None:
    argv, bad = case
    rc = _run_cli(argv)
    event(f"{argv[0]} bad={bad} rc={rc}")
    err = capsys.readouterr().err
    assert "Traceback" not in err, (argv, err)
    assert rc == (0 if bad is None else 2), (argv, rc, err)
    if bad is not None:
        assert err.strip().count("\n") == 0 and "error" in err, (argv, err)


CLI_ARGV = st.one_of(
    st.just(["policies"]),
    st.sampled_from(["/no/such/dir/out.json", "/dev/null/x.json", "", "configs", "/proc/version"]).map(
        lambda p: ["replay", p]
    ),
    st.lists(st.sampled_from(["--x", "evaluate", "--episodes", "-1", "bogus", "--help-me", "="]), max_size=4),
)


_JSON_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=False), st.text(max_size=4))
REPLAY_DOCS = st.one_of(
    st.fixed_dictionaries(
        {},
        optional={
            "method": st.sampled_from(["cma", "ppo", "x", 1]),
            "scenario": st.sampled_from(["default", "nope", 3]),
            "vehicle": st.sampled_from(["ardrone2", "nope", None]),
            "shield": st.sampled_from(["default", "paper", "nope", True]),
            "seed": st.one_of(st.integers(-1, 3), _JSON_VALUES),
            "start": st.one_of(st.lists(_JSON_VALUES, max_size=13), _JSON_VALUES),
            "actions": st.one_of(
                st.lists(st.lists(st.floats(-2, 2), min_size=0, max_size=4), max_size=3), _JSON_VALUES
            ),
            "worst": st.one_of(
                st.fixed_dictionaries(
                    {},
                    optional={
                        "start": st.one_of(st.lists(st.floats(-1, 7), max_size=13), _JSON_VALUES),
                        "actions": st.lists(st.lists(st.floats(-1.5, 1.5), max_size=4), max_size=3),
                        "clearance": _JSON_VALUES,
                    },
                ),
                _JSON_VALUES,
            ),
        },
    ),
    st.lists(_JSON_VALUES, max_size=3),
    _JSON_VALUES,
)


@_fuzz(80)
@given(doc=REPLAY_DOCS, no_shield=st.booleans())
def test_fuzz_cli_replay_file(doc, no_shield, tmp_path, capsys) -> None:
    """A replay of any JSON document exits 0 or 2, never with a traceback."""
    import json

    path = tmp_path / "attack.json"
    path.write_text(json.dumps(doc))
    rc = _run_cli(["replay", str(path), *(["--no-shield"] if no_shield else [])])
    event(f"replay rc={rc}")
    assert rc in (0, 2), (doc, rc)
    assert "Traceback" not in capsys.readouterr().err


@_fuzz(60)
@given(argv=CLI_ARGV)
def test_fuzz_cli_arguments(argv, capsys) -> None:
    rc = _run_cli(argv)
    event(f"{argv[:1]} rc={rc}")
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


@pytest.mark.parametrize("action", [np.array(["a", "b", "c"]), ["x", 0.0, 0.0], [1j, 0.0, 0.0]])
def test_shield_names_a_non_numeric_action(action) -> None:
    """A non-numeric action used to reach the shield's float conversion and fail without naming ``action``."""
    shielded = ACAShield(gym.make("ACARoom-v0"))
    shielded.reset(seed=0)
    with pytest.raises(TypeError, match="action must be numeric"):
        shielded.step(action)
    shielded.close()
