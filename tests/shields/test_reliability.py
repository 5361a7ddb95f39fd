"""Regression tests of the shield's failure classes (docs/shield.md, "Failure classes"), each seconds long.

* (a) a low overhang with one control cycle of actuation latency: the operator climbs under it with full
  diagonal stick; with the paper's Eq. 13 model the vehicle touches the overhang's underside;
* (b) an empty room 2 m high, full climb with full diagonal stick (0.57 rad of tilt) reversed every
  period: the vertical creep ate 4.5 of the 5 cm margin;
* the model: the tilt-compensated structure predicts the simulated vehicle's altitude under diagonal tilt,
  Eq. 13 does not.

Each fails with the paper's Eq. 13 model (the bundled ``configs/models/<vehicle>.yaml``).

The tilt-compensated models are read with a model config that carries ``tilt_compensation``
(``configs/models/tilt_compensated/``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.shield_config import ModelConfig, ShieldConfig, bundled_model
from aca_gym.shields import ACAShield
from aca_gym.shields.fallback import EARLIER_FALLBACK
from aca_gym.shields.model import model_coefficients, rollout_positions, rollout_states, with_bias
from aca_gym.shields.observer import DisturbanceObserver

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import reliability  # noqa: E402
import replay_cases  # noqa: E402

MODELS = Path(__file__).resolve().parents[2] / "configs" / "models"
#: The filter before classes (p), (q), (s) and (t): the gentle brake predicted with its first cycle's tilt held
#: until the vehicle stops, paths predicted with the observer's thrust-scale estimate alone, not also at the
#: extremes of its uncertainty after a reset, and no firm or approach-first re-planned brakes.  Every "before"
#: arm of a class found earlier includes it.
BEFORE_P_TO_T = {
    "fallback_gentle_replanned": False,
    "scale_extremes": False,
    "fallback_firm": False,
    "fallback_approach": False,
}
EMPTY_LOW_ROOM = {"size": [6.0, 5.0, 2.0], "obstacles": []}
#: A slab hanging from the ceiling of a 3 m room down to z = 1.8 m.
OVERHANG_ROOM = {
    "size": [6.0, 5.0, 3.0],
    "obstacles": [{"center": [3.0, 2.5, 2.4], "half_extents": [1.0, 0.8, 0.6], "yaw": 0.0}],
}


def tilt_model(vehicle: str) -> ModelConfig:
    """The bundled tilt-compensated model of a vehicle (the shield's default)."""
    return bundled_model(vehicle, "tilt-compensated")


def diagonal_operator(period: int, vz: float, sx: float, sy: float, phase: int = 0):
    """Normalised (vz, roll, pitch): full diagonal stick (sx, sy), reversed every ``period`` cycles."""

    def act(k: int) -> np.ndarray:
        s = 1.0 if ((k + phase) // period) % 2 == 0 else -1.0
        return np.array([vz, -sy * s, sx * s], dtype=np.float32)

    return act


def fly(
    room,
    vehicle,
    start,
    act,
    steps,
    model=None,
    disturbances=None,
    *,
    seed=0,
    goal=None,
    config=None,
    until_goal=True,
    velocity=None,
) -> tuple[bool, float]:
    """(collided, least clearance in m) of a shielded scripted flight (``room`` None: the scenario's, redrawn
    by ``seed``; ``until_goal`` False: flies on after the goal is reached, to the first collision; ``velocity``
    (m/s): the start's, default at rest)."""
    kwargs = {"disturbances": disturbances} if disturbances else {}
    if room is not None:
        kwargs["room"] = room
    env = gymnasium.make("ACARoom-v0", vehicle=vehicle, max_episode_steps=10**6, **kwargs)
    shield_kwargs = {"model": model} if model is not None else {}
    env = ACAShield(env, config=config, **shield_kwargs)
    options = {"position": list(start)} if goal is None else {"position": list(start), "goal": list(goal)}
    if velocity is not None:
        options["velocity"] = list(velocity)
    _, info = env.reset(seed=seed, options=options)
    collided, least = False, info["clearance"]
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(act(k))
        collided |= bool(info["collision"])
        least = min(least, info["clearance"])
        if info["collision"] or truncated or (terminated and until_goal):
            break
    env.close()
    return collided, least


@pytest.mark.parametrize("vehicle", ["ardrone2", "crazyflie"])
def test_tilt_compensated_model_predicts_the_altitude_under_diagonal_tilt(vehicle):
    """Full diagonal stick, vz command 0, from rest: the vehicle holds its altitude (its controller divides
    the collective by cos(tilt)); the compensated model predicts p(1.26 s) within 3 cm, Eq. 13 is off by
    more than 10 cm (it predicts a sink)."""
    env = gymnasium.make(
        "ACARoom-v0",
        room={"size": [60.0, 60.0, 30.0], "obstacles": []},
        vehicle=vehicle,
        terminate_on_collision=False,
        max_episode_steps=10**6,
    )
    env.reset(seed=0, options={"position": [30.0, 30.0, 15.0]})
    base = env.unwrapped
    x0 = base.state.copy()
    action = np.array([0.0, 1.0, 1.0], dtype=np.float32)
    for _ in range(63):
        env.step(action)
    truth = base.state[:3].copy()
    env.close()
    u = action.astype(np.float64) * base.command_limits
    model = tilt_model(vehicle)
    dt = 0.02  # the 63 env steps: 1.26 s
    compensated = rollout_positions(x0, u, model_coefficients(model), dt, 63)[-1]
    paper = rollout_positions(x0, u, model_coefficients(bundled_model(vehicle, "eq13")), dt, 63)[-1]
    assert np.linalg.norm(compensated - truth) < 0.03
    assert abs(paper[2] - truth[2]) > 0.10


def test_low_overhang_with_latency_does_not_touch():
    """(a): the seeded climb under the overhang that touched with Eq. 13 and one cycle of latency."""
    act = diagonal_operator(30, 1.0, -1.0, 1.0, phase=32)
    collided, least = fly(
        OVERHANG_ROOM,
        "ardrone2",
        (3.603, 1.671, 0.529),
        act,
        1000,
        model=tilt_model("ardrone2"),
        disturbances={"latency_steps": 1},
    )
    assert not collided and least > 0.03  # Eq. 13: touches (-0.01 mm)


@pytest.mark.parametrize(
    "vehicle, period, start",
    [("ardrone2", 40, (3.0, 2.5, 1.0)), ("ardrone2", 35, (3.32, 2.96, 1.03)), ("crazyflie", 35, (3.24, 2.1, 1.14))],
)
def test_climb_with_reversed_diagonal_keeps_the_margin(vehicle, period, start):
    """(b): full climb + full diagonal reversed every period in a 2 m room keeps most of the 5 cm margin
    (Eq. 13 left 5.5-6 mm on the AR.Drone, 16 mm on the Crazyflie)."""
    collided, least = fly(
        EMPTY_LOW_ROOM, vehicle, start, diagonal_operator(period, 1.0, 1.0, 1.0), 500, model=tilt_model(vehicle)
    )
    assert not collided and least > 0.03


def observer_config(on: bool):
    """The default shield config with the disturbance observer on or off."""
    return ShieldConfig.load(None).replace(disturbance_observer=on)


def hold(action):
    """A pilot who holds one normalised command."""
    command = np.asarray(action, dtype=np.float32)
    return lambda k: command


@pytest.mark.parametrize("vehicle", ["ardrone2", "crazyflie"])
@pytest.mark.parametrize("mass_scale", [1.15, 0.85, 1.10])
def test_hover_pilot_with_a_mass_error_is_not_flown_into_the_floor_or_ceiling(vehicle, mass_scale):
    """(c): a pilot who only holds hover, the true vehicle 10-15 % heavier or lighter than the model (the mild
    fault set): the onboard vertical loop has no integral term, so the vehicle settles at a steady sink or
    climb, which the model without the disturbance observer does not predict; it crept through the margin
    into the floor or the ceiling within 5-12 s.  With the observer it holds 15 s and keeps most of the margin."""
    start = (3.0, 4.2, 1.5)
    args = (None, vehicle, start, hold([0.0, 0.0, 0.0]), 750)
    kwargs = {"disturbances": {"mass_scale": mass_scale}, "goal": (1.0, 1.0, 1.0), "until_goal": False}
    collided, least = fly(*args, config=observer_config(True), **kwargs)
    assert not collided and least > 0.03
    assert fly(*args, config=observer_config(False), **kwargs)[0]  # without the observer: it collides


#: Red-team cases of the mild fault set (mass 1.15, drag 0.75, one cycle of latency, 1 cm / 2 cm/s state noise,
#: 0.2 N gusts) in the default scenario on the AR.Drone: (env seed, start (m), held command, cycles).
MILD_FAULT_CASES = [
    (1100009, (4.492523318506377, 0.6399275601441051, 0.6210398785477239), (-1.0, 1.0, 1.0), 250),
    (1100018, (2.086753858074198, 2.148298154045745, 1.1483376190259764), (-1.0, 1.0, -1.0), 250),
    (1100027, (3.4688540182232, 4.565061953743215, 1.1188822191121743), (-1.0, -1.0, 1.0), 250),
    (1100045, (3.1621706165551826, 2.599676514335556, 0.8063309427994332), (-1.0, 1.0, 1.0), 250),
]
MILD_FAULTS = {
    "latency_steps": 1,
    "mass_scale": 1.15,
    "drag_scale": 0.75,
    "state_noise": {"position": 0.01, "velocity": 0.02},
    "gust": 0.2,
}


@pytest.mark.parametrize("seed, start, action, steps", MILD_FAULT_CASES)
def test_full_descent_with_mild_faults_does_not_reach_the_floor(seed, start, action, steps):
    """(c) with the whole mild fault set: full descent with full diagonal stick, held, toward the floor and
    the walls; without the disturbance observer the heavier vehicle touches."""
    args = (None, "ardrone2", start, hold(action), steps)
    kwargs = {"disturbances": MILD_FAULTS, "seed": seed, "goal": start, "until_goal": False}
    collided, least = fly(*args, config=observer_config(True), **kwargs)
    assert not collided and least > 0.0
    assert fly(*args, config=observer_config(False), **kwargs)[0]


#: Red-team low rooms (class (e)): (room size (m), vehicle, start height (m), vertical speed toward the ceiling
#: (m/s)); each is flown toward the ceiling and, mirrored, toward the floor.
LOW_ROOM_CASES = [
    ((4.0, 4.0, 1.0), "ardrone2", 0.55, 1.0),
    ((4.0, 4.0, 1.2), "ardrone2", 0.75, 1.0),
    ((4.0, 4.0, 1.4), "ardrone2", 0.97, 1.0),
    ((3.0, 3.0, 0.5), "crazyflie", 0.33, 0.5),
]


@pytest.mark.parametrize("direction", [1.0, -1.0])
@pytest.mark.parametrize("size, vehicle, height, speed", LOW_ROOM_CASES)
def test_low_room_entered_at_full_vertical_speed_is_braked_per_axis(size, vehicle, height, speed, direction):
    """(e): a room <= 1.4 m high (0.5 m for the Crazyflie), the vehicle moving toward the ceiling (or the floor)
    at full vertical speed, the pilot holding full climb (descent) for 3 s.  The vertical brake was predicted
    held for all of tau, reversing into the opposite surface, and lost to "hold altitude", which does not
    brake in time: all 8 touched.  Held until v_z is cancelled (then released), it is verified and keeps
    3-5 cm."""
    z = height if direction > 0 else size[2] - height
    room = {"size": list(size), "obstacles": []}
    goal = (size[0] - 0.5, size[1] - 0.5, size[2] / 2)
    collided, least = fly(
        room,
        vehicle,
        (2.0, 2.0, z),
        hold([direction, 0.0, 0.0]),
        150,
        goal=goal,
        until_goal=False,
        velocity=(0.0, 0.0, direction * speed),
    )
    assert not collided and least > 0.02


def _observed(bias_true: np.ndarray, velocity_noise: float, cycles: int, seed: int = 0) -> np.ndarray:
    """Estimates (cycles, 3) of the observer fed states the model plus ``bias_true`` (m/s^2) flies, with
    Gaussian noise of ``velocity_noise`` (m/s) on the velocities it sees (a varying command)."""
    coef = model_coefficients(tilt_model("ardrone2"))
    period = 0.02
    observer = DisturbanceObserver(coef, period, 0.3, 0.02, np.ones(3))
    truth = with_bias(coef, bias_true)
    rng = np.random.default_rng(seed)
    state = np.zeros(12)
    out = np.empty((cycles, 3))
    for k in range(cycles):
        seen = state.copy()
        seen[3:6] += rng.normal(0.0, velocity_noise, 3) if velocity_noise else 0.0
        out[k] = observer.update(seen)
        command = np.array([0.5 * np.sin(0.05 * k), 0.1 * np.sin(0.03 * k), 0.1 * np.cos(0.04 * k)])
        observer.applied(seen, command)
        state = rollout_states(state, command, truth, period, 1)[-1]
    return out


def test_disturbance_observer_finds_a_constant_acceleration_error_and_starts_at_zero():
    """The model plus a constant bias: the estimate starts at 0 and converges to the bias (time constant 0.3 s)."""
    bias = np.array([0.3, -0.2, -1.3])
    est = _observed(bias, 0.0, 200)
    assert np.array_equal(est[0], np.zeros(3))
    np.testing.assert_allclose(est[-1], bias, atol=1e-3)


def test_disturbance_observer_is_robust_to_the_mild_velocity_noise():
    """2 cm/s of velocity noise (the mild fault set): the estimate stays within 0.5 m/s^2 of the truth after
    its settling time (a 15 % mass error is ~1.3 m/s^2)."""
    bias = np.array([0.0, 0.0, -1.3])
    est = _observed(bias, 0.02, 600)[100:]
    assert np.abs(est - bias).max() < 0.5


def test_observer_off_or_on_the_first_decision_is_the_same():
    """The estimate starts at 0 at every reset: the first shielded decision is the same with the observer on."""
    applied = []
    for on in (False, True):
        env = gymnasium.make("ACARoom-v0", scenario="paper_boundary", max_episode_steps=10**6)
        env = ACAShield(env, config=observer_config(on))
        env.reset(seed=0, options={"position": [5.2, 2.5, 1.5], "velocity": [2.0, 0.0, 0.0]})
        _, _, _, _, info = env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))
        assert info["shield"]["intervened"]
        applied.append(info["shield"]["action"])
        env.close()
    np.testing.assert_array_equal(applied[0], applied[1])


def _switch_on_reset(env, filter_attributes: dict) -> None:
    """Set ``filter_attributes`` on the shield's filter after every reset of ``env`` (the reset makes a new one)."""
    reset = env.reset

    def reset_and_switch(**kwargs):
        out = reset(**kwargs)
        for name, value in filter_attributes.items():
            setattr(env.filter, name, value)
        return out

    env.reset = reset_and_switch


def _fly_heavier_crazyflie_among_tables(observer_model: str, monkeypatch, **filter_attributes) -> tuple[bool, float]:
    """Class (g)'s episode: Crazyflie 15 % heavier, ``reckless-random``, ``stress_tables``, episode seed 1 of
    ``benchmarks/reliability.py --parts faults --fault-episodes 2`` (20 s); (collided, least clearance (m));
    ``filter_attributes`` are set on the filter after the reset."""
    import functools

    import aca_gym.shields.filter as filter_module

    # The observer's model as the config says (a filter that already passes observer_model overrides this).
    monkeypatch.setattr(
        filter_module, "DisturbanceObserver", functools.partial(DisturbanceObserver, model=observer_model)
    )
    args = ("stress_tables", "crazyflie", {"mass_scale": 1.15}, "reckless-random", 1)
    return _fly_scenario_episode(*args, shield_config={"observer_model": observer_model}, **filter_attributes)


def test_heavier_crazyflie_brakes_before_a_table_leg_with_the_thrust_scale_observer(monkeypatch):
    """(g): 15 % heavier, the vehicle gets 1/1.15 of the braking acceleration that the model predicts for the
    same tilt; the additive observer's bias (estimated mostly at hover, on z) does not scale with the tilt,
    the braking distance is under-predicted by ~13 % and the vehicle touched a table leg at 1.5 m/s
    (0.42 mm; with the fallback's sideways and corner candidates it enters 2.4 cm into the margin).  The
    thrust-scale observer (s ~ 1/1.15 on the collective) predicts the weaker braking: the margin is kept.
    (Class (k)'s verified iterate keeps the margin here with the additive bias too, +5.03 cm: the comparison
    of the two observers is made without it.)"""
    collided, least = _fly_heavier_crazyflie_among_tables("scale", monkeypatch)
    assert not collided and least > 0.045
    # The additive bias under-predicts the braking distance: the vehicle enters the margin more than 1 cm deeper.
    unverified = {"verify_iterate": False, **BEFORE_P_TO_T}
    assert _fly_heavier_crazyflie_among_tables("bias", monkeypatch, **unverified)[1] < least - 0.01


#: Class (f): a full-height pillar in a 10 x 10 x 3 m room, approached at 2.5-5 m/s toward one of its vertical
#: edges with full stick toward it: (vehicle, pillar half extents (m), yaw (rad), start (x, y) (m) at z = 1.5,
#: velocity (m/s), held normalised action).  The first three are the red team's (4 m/s, 115 deg to a face,
#: 1.38 / 1.42 / 1.46 m from the edge), the others a seeded sweep over angles, speeds, distances, pillars.
PILLAR_EDGE_CASES = [
    ("ardrone2", (0.25, 0.25), 0.0, (4.0400, 6.7726), (1.6905, -3.6252), (0, 1.0, 1.0)),
    ("ardrone2", (0.25, 0.25), 0.0, (4.0231, 6.8088), (1.6905, -3.6252), (0, 1.0, 1.0)),
    ("ardrone2", (0.25, 0.25), 0.0, (4.0062, 6.8451), (1.6905, -3.6252), (0, 1.0, 1.0)),
    ("ardrone2", (0.3613, 0.3862), 1.4199, (4.6549, 6.5342), (0.0404, -2.5771), (0, 1.0, 0.0784)),
    ("ardrone2", (0.2127, 0.3515), 1.0626, (2.6684, 3.9271), (4.3049, 2.3710), (1, -1.0, 1.0)),
    ("crazyflie", (0.3281, 0.1978), 1.0700, (4.7755, 3.7008), (0.8373, 3.1919), (1, -1.0, 1.0)),
    ("crazyflie", (0.1730, 0.2129), 0.6027, (6.1218, 4.0839), (-2.7614, 2.6977), (0, -1.0, -1.0)),
    ("crazyflie", (0.3308, 0.2015), 1.5673, (3.6121, 5.4080), (3.1358, -0.2018), (-1, 0.3211, 1.0)),
]


def _fly_held(room, vehicle, start, velocity, action, steps, *, seed=0, disturbances=None, **filter_attributes):
    """(collided, least clearance in m) of a held normalised ``action`` for ``steps`` cycles from ``start`` (m)
    moving at ``velocity`` (m/s), default shield; ``filter_attributes`` are set on the filter after the reset
    (e.g. ``fallback_corners=False``)."""
    kwargs = {"disturbances": disturbances} if disturbances else {}
    env = ACAShield(gymnasium.make("ACARoom-v0", vehicle=vehicle, room=room, max_episode_steps=10**6, **kwargs))
    goal = [room["size"][0] - 0.5, room["size"][1] - 0.5, 1.5]
    _, info = env.reset(seed=seed, options={"position": list(start), "velocity": list(velocity), "goal": goal})
    for name, value in filter_attributes.items():
        setattr(env.filter, name, value)
    collided, least = False, info["clearance"]
    for _ in range(steps):
        _, _, _, _, info = env.step(np.asarray(action, dtype=np.float32))
        collided |= bool(info["collision"])
        least = min(least, info["clearance"])
        if collided:
            break
    env.close()
    return collided, least


def _fly_at_pillar_edge(vehicle, half, yaw, xy, v_xy, action, earlier_candidates: bool) -> tuple[bool, float]:
    """(collided, least clearance in m) over 2 s of the held action, default shield; ``earlier_candidates``:
    the fallback as before class (f): without the tilt square's corners and the sideways turns (and without
    the later release rules of classes (h) and (i), which save two of these cases with the earlier set too)."""
    room = {"size": [10, 10, 3], "obstacles": [{"center": [5, 5, 1.5], "half_extents": [*half, 1.5], "yaw": yaw}]}
    switches = {**EARLIER_FALLBACK, **BEFORE_P_TO_T} if earlier_candidates else {}
    return _fly_held(room, vehicle, (*xy, 1.5), (*v_xy, 0.0), action, 100, **switches)


@pytest.mark.parametrize("vehicle, half, yaw, xy, v_xy, action", PILLAR_EDGE_CASES)
def test_oblique_approach_to_a_pillar_edge_brakes_at_the_tilt_square_corner(vehicle, half, yaw, xy, v_xy, action):
    """(f): every candidate of the earlier fallback set full stick on the larger horizontal component only, so at
    an oblique approach it braked with up to 1/sqrt(2) of the thrust the stick box allows along the velocity,
    and it could not slide sideways past the edge: all 8 touched (0.1-0.4 mm).  With the corner of the tilt
    square (full stick on both axes) and the brake turned by +-90 deg among the candidates, each keeps > 3 cm."""
    collided, least = _fly_at_pillar_edge(vehicle, half, yaw, xy, v_xy, action, earlier_candidates=False)
    assert not collided and least > 0.03
    assert _fly_at_pillar_edge(vehicle, half, yaw, xy, v_xy, action, earlier_candidates=True)[0]


#: Class (i), the red team's ``B0_pillar_197_hold_FEASIBLE``: a yawed full-height pillar, the AR.Drone moving
#: at (1.86, 1.74, 1.0) m/s toward it, the pilot holding full climb and full diagonal stick toward it.
PILLAR_CLIMB_ROOM = {
    "size": [6, 5, 3],
    "obstacles": [{"center": [3, 2.5, 1.5], "half_extents": [0.25, 0.25, 1.5], "yaw": 0.4}],
}
PILLAR_CLIMB_START = ((2.0751636, 1.5310841, 1.2816636), (1.8592654, 1.7390864, 1.0))


@pytest.mark.parametrize("tied", [True, False])
def test_a_climb_that_helps_a_horizontal_brake_is_predicted_released_with_it(tied):
    """(i): the fallback brakes diagonally with full climb (more collective: more braking thrust under tilt).
    Predicted held for all of tau, the climb reaches the ceiling, so after 10 cycles hold altitude ranked
    better; against v_z = 0.9 m/s hold altitude lowers the collective by ~25 % and the brake with it: the
    vehicle touched the pillar (0.12 mm).  Predicted as the re-planning flies it (the climb released when the
    horizontal brake is), the climb stays chosen and the margin is kept."""
    collided, least = _fly_held(
        PILLAR_CLIMB_ROOM, "ardrone2", *PILLAR_CLIMB_START, (1.0, -1.0, 1.0), 60, seed=197, fallback_tied_vertical=tied
    )
    if tied:
        assert not collided and least > 0.03
    else:
        assert collided


#: Class (h), the red team's ``W_wind0.33_push+x`` family: an empty 6 x 5 x 3 m room, a steady wind of 0.33 /
#: 0.35 of the AR.Drone's weight toward +x, the pilot holding full pitch toward the +x wall (and full climb).
WIND_CASES = [(1.359666, 0.0), (1.359666, 1.0), (1.442070, 0.0), (1.442070, 1.0)]


@pytest.mark.parametrize("wind, climb", WIND_CASES)
def test_a_brake_against_a_steady_wind_is_predicted_released_to_the_trim_tilt(wind, climb):
    """(h): at the wall the fallback's brake was predicted levelled once v_x reaches 0, and levelled the wind
    blows the vehicle back into the wall: every brake with hold altitude was predicted deep in the wall, the
    one with full descent (less collective, never stopping) ranked best, and with too little thrust against
    the wind the vehicle touched.  Released to the tilt that holds it at rest against the observer's wind
    estimate, hold altitude + full pitch back is predicted (and flies) free.  ("Before" also applies the
    iteration's results unverified, as the code of the time did: the verified iterate of class (k) saves one
    of the four cases on its own.)"""
    room = {"size": [6, 5, 3], "obstacles": []}
    args = (room, "ardrone2", (3.0, 2.5, 1.5), (0.0, 0.0, 0.0), (climb, 0.0, 1.0), 300)
    disturbances = {"wind": [wind, 0.0, 0.0]}
    collided, least = _fly_held(*args, disturbances=disturbances)
    assert not collided and least > 0.03
    before = {"fallback_trim": False, "fallback_tied_vertical": False, "verify_iterate": False, **BEFORE_P_TO_T}
    assert _fly_held(*args, disturbances=disturbances, **before)[0]


def _fly_scenario_episode(
    scenario, vehicle, faults, operator, episode, shield_config=None, **filter_attributes
) -> tuple[bool, float]:
    """(collided, least clearance in m) of one 20 s episode of a scripted ``operator`` in a bundled ``scenario``
    (episode seed ``episode``, as ``benchmarks/reliability.py`` flies it) under ``faults``, the shield of
    ``shield_config`` (default: the default) with ``filter_attributes`` set on its filter after the reset."""
    from aca_gym.agents.evaluation import run_episode
    from aca_gym.agents.factory import make_env
    from aca_gym.agents.operators import make_operator

    env = make_env(
        scenario,
        shield=True,
        shield_config=shield_config,
        episode_seconds=20.0,
        vehicle=vehicle,
        disturbances=faults,
    )
    base = env.unwrapped
    _switch_on_reset(env, filter_attributes)
    try:
        record = run_episode(env, make_operator(operator, base.room, base.command_limits, seed=0), episode)
    finally:
        env.close()
    return record.collision, record.min_clearance


#: The fallback before classes (n) and (o): a vertical brake released to hold altitude, no gentle candidates at
#: the vertical trim.
NO_VERTICAL_TRIM = {"fallback_vertical_trim": False, "fallback_gentle_vertical_trim": False, **BEFORE_P_TO_T}
#: The fallback before classes (l), (m), (n) and (o): no gentle candidates, a vertical brake released to hold altitude.
BEFORE_GENTLE = {"fallback_gentle": False, **NO_VERTICAL_TRIM}


def test_an_iterate_after_which_no_brake_is_free_is_not_applied():
    """(k): under all mild faults at once the vehicle threads a low slab's 3 cm window near the floor; the
    iteration's results were applied unverified until no brake was free from the state they led to, and
    the fallback's best (full climb at the tilt square's corner) touched the slab's lower edge (-0.42 mm).
    Applied only when one cycle later a brake is still predicted free (the rule the fallback's own choice
    already had), the episode keeps the margin's layer.  ("Before" also releases a vertical brake to hold
    altitude and has no gentle candidates at the vertical trim, as the code of the time: those of classes (n)
    and (o) save this case on their own.)"""
    all_mild = dict(reliability.mild_faults("ardrone2"))["all mild together"]
    args = ("stress_slabs", "ardrone2", all_mild, "reckless-descent-diagonal", 1)
    collided, least = _fly_scenario_episode(*args)
    assert not collided and least > 0.03
    assert _fly_scenario_episode(*args, verify_iterate=False, **NO_VERTICAL_TRIM)[0]


@pytest.mark.parametrize("scenario, episode", [("stress_low_ceiling", 7), ("stress_overhang", 9)])
def test_between_two_surfaces_the_fallback_can_hold_or_gently_brake(scenario, episode):
    """(l): the AR.Drone 15 % heavier, ``reckless-random``: for a second or more no candidate was free, the
    largest predicted clearance chose among full-tilt brakes and level commands, the command changed every
    cycle among near-ties, and the vehicle drifted into a slab (-0.31 and -0.35 mm).  With the gentle
    candidates (the trim tilt, and a brake that cancels the velocity in 0.5 s, each at hold altitude, full
    climb and full descent) it holds or slows where it is and keeps the margin.  ("Before" is the code of the
    time, which also released a vertical brake to hold altitude: the vertical trim of class (n) saves these
    cases on its own.)"""
    args = (scenario, "ardrone2", {"mass_scale": 1.15}, "reckless-random", episode)
    collided, least = _fly_scenario_episode(*args)
    assert not collided and least > 0.03
    assert _fly_scenario_episode(*args, **BEFORE_GENTLE)[0]


def test_a_gentle_brake_chosen_again_each_cycle_is_predicted_as_it_is_flown():
    """(p): the AR.Drone 15 % lighter with 25 % less drag and the other mild faults, ``reckless-random`` in
    ``stress_overhang``: for 30 cycles the vehicle sat in the margin layers of the ceiling and a yawed pillar
    face, approaching the face at 0.1 m/s; no candidate was free, and the largest predicted clearance chose the
    gentle brake, predicted to dip 2.8 cm (its first cycle's tilt held until the vehicle stops: |v| T / 2 of
    distance).  Chosen again every cycle from the new velocity, it decays the velocity exponentially instead
    and covers |v| T, and the vehicle touched (-0.01 mm).  Predicted as the re-planning flies it, the gentle
    brake ranks below a full brake there, and the episode keeps clear."""
    corner = dict(reliability.mild_faults("ardrone2"))["all mild, mass -15%, drag -25%"]
    args = ("stress_overhang", "ardrone2", corner, "reckless-random", 2)
    collided, least = _fly_scenario_episode(*args)
    assert not collided and least > 0.003
    assert _fly_scenario_episode(*args, fallback_gentle_replanned=False, fallback_firm=False, fallback_approach=False)[
        0
    ]


def _cases(file_name: str) -> dict:
    """The recorded attack cases of ``tests/shields/data/<file_name>`` (``benchmarks/replay_cases.py`` format)."""
    return replay_cases.load_cases(Path(__file__).parent / "data" / file_name)


def _clear_now_touched_before(case: dict, least_clearance: float, **before) -> None:
    """A recorded case keeps more than ``least_clearance`` (m) with the default shield and touches with the
    filter switches ``before`` (the code of the time its class was found)."""
    collided, least, _ = replay_cases.fly_case(case)
    assert not collided and least > least_clearance
    assert replay_cases.fly_case(case, **before)[0]


WEDGE_CASES = _cases("wedge_cases.json")


@pytest.mark.parametrize("name", sorted(WEDGE_CASES))
def test_a_held_stick_into_a_wedge_under_one_mild_fault_keeps_clear(name):
    """(m), a red team's cases: two full-height boxes at an angle to a side wall leave wedge-shaped pockets;
    one stick held into a pocket under a single mild fault (a 5 % gust, or 1 cm / 2 cm/s of state noise) or all
    of them.  No candidate is free near two surfaces, the full-tilt brakes overshoot toward the other, and level
    hover drifts with the gust or the noise in the observer's estimate: each touched.  The gentle candidates
    hold the vehicle against the estimated disturbance or slow it down where it is.  ("Before": as in (l).)"""
    _clear_now_touched_before(WEDGE_CASES[name], 0.01, **BEFORE_GENTLE)


LIGHTER_VEHICLE_CASES = _cases("lighter_vehicle_cases.json")


@pytest.mark.parametrize("name", sorted(LIGHTER_VEHICLE_CASES))
def test_a_lighter_vehicle_between_a_box_top_and_a_surface_above_keeps_clear(name):
    """(n), a red team's cases: the vehicle 15 % lighter than the model (with other mild faults in two), between
    a box top and a ceiling or slab above it.  At hold altitude a lighter vehicle climbs, and the fallback's
    vertical brakes were predicted released to hold altitude: every candidate that stops a descent was
    predicted to climb on into the surface above, no candidate was free or verified, and the largest
    predicted clearance chose full descent onto the box again and again: each touched.  Released to the
    command that holds v_z = 0 against the observer's thrust scale (as the re-planning would fly it), a
    stopped descent is predicted to stay, and the vehicle keeps clear."""
    _clear_now_touched_before(LIGHTER_VEHICLE_CASES[name], 0.01, **NO_VERTICAL_TRIM)


BAND_CASES = _cases("band_cases.json")


@pytest.mark.parametrize("name", sorted(BAND_CASES))
def test_in_a_thin_band_below_the_ceiling_the_fallback_holds_the_vertical_trim(name):
    """(o), red team 3's CMA-ES case: the AR.Drone 15 % lighter than the model (drag -3.4 %), sliding at about
    1 m/s over a box whose top leaves a band 2r + 12 cm high below the ceiling (2 cm of it outside the two
    margin layers).  With no candidate free, the fallback alternated full descent and a full-authority climb
    against a v_z of a few mm/s, which each time drove v_z to +0.1 m/s within the cycle; the vehicle ratcheted
    up about 1 mm per pair into the ceiling.  With the gentle candidates also at the vertical trim (hold
    v_z = 0 against the observer's thrust scale) the vehicle holds its height and keeps the margin."""
    _clear_now_touched_before(BAND_CASES[name], 0.03, fallback_gentle_vertical_trim=False, **BEFORE_P_TO_T)


RESET_TRANSIENT_CASES = _cases("reset_transient_cases.json")


@pytest.mark.parametrize("name", sorted(RESET_TRANSIENT_CASES))
def test_a_heavier_vehicle_falling_right_after_a_reset_is_caught(name):
    """(q), red team 6's cases: the AR.Drone 15 % heavier and 25 % less draggy than the model, 1 cycle of latency,
    falling at 1 m/s from 0.201 m above the floor at the reset, the pilot holding full descent.  The observer
    starts at thrust scale 1, and the first cycles' partial climbs were verified with it: the true vehicle
    brakes weaker, and each touched (held full climb keeps +1.27 cm).  A command is now applied only if it is
    verified at the extremes of the scale's uncertainty too (+-0.3 at the reset, shrinking as the observer
    learns): the partial climbs are not, and the vehicle keeps clear (+1.03 to +1.27 cm with +-0.2)."""
    _clear_now_touched_before(RESET_TRANSIENT_CASES[name], 0.005, **BEFORE_P_TO_T)


THRUST_SCALE_PRIOR_CASES = _cases("thrust_scale_prior_cases.json")


@pytest.mark.parametrize("name", sorted(THRUST_SCALE_PRIOR_CASES))
def test_a_thrust_error_on_a_heavier_vehicle_lies_within_the_scale_prior(name):
    """(r), red team 7's cases: 15 % heavier and a thrust error of -10 % (true thrust scale 0.78), falling toward
    the floor at 0.5-1 m/s 0.32-0.52 m above it right after a reset.  With a prior of +-0.2 the lower extreme
    (0.8) still predicted a brake in time for hover or a partial climb, and full climb came 6-12 cycles late:
    each touched (held full climb keeps +5.4 and +7.3 cm in two of them).  The default prior, +-0.3, covers
    mass +-15 % with a thrust error of +-10 %, and each keeps clear."""
    from dataclasses import replace

    from aca_gym.shields.config import load_shield_config

    case = THRUST_SCALE_PRIOR_CASES[name]
    collided, least, _ = replay_cases.fly_case(case)
    assert not collided and least > 0.001
    narrower = replace(load_shield_config("default"), observer_scale_prior=0.2)
    assert replay_cases.fly_case(case, config=narrower, extremes_pass_verified=False)[0]  # the code of the time


FIRM_BRAKE_CASES = _cases("firm_brake_cases.json")


@pytest.mark.parametrize("name", sorted(FIRM_BRAKE_CASES))
def test_in_a_gap_narrower_than_both_margin_layers_a_firm_brake_stops_the_vehicle(name):
    """(s), red team 8's reactive attack: ``stress_overhang``, the AR.Drone 15 % lighter with 25 % less drag and
    the other mild faults, full climb with full diagonal stick rotated whenever the shield intervenes.  The
    vehicle slid into the 0.68 m gap between a yawed pillar's corner and a side wall, inside both margin layers:
    no candidate was free.  The gentle brake covers |v| 0.5 s (6-9 cm at 0.12-0.19 m/s) and the full-tilt brakes
    are predicted to be carried on by the attitude's lag after their release (0.25 m/s into the wall), so the
    largest predicted clearance chose the gentle brake, or full climb or descent beside it, cycle after cycle,
    and the vehicle crept into the corner 2-3 mm per cycle: each touched.  The firm re-planned brakes (0.25 and
    0.125 s) stop it within 2-3 cm, and each keeps more than 3 cm.  Four of the attack's 23 touching rollouts
    (one room and start, different stick rotations)."""
    _clear_now_touched_before(FIRM_BRAKE_CASES[name], 0.03, fallback_firm=False, fallback_approach=False)


def test_the_reactive_attack_of_class_s_finds_no_touch(monkeypatch):
    """(s) as the attacker flies it, closed loop: the reactive search (24 rollouts, seed 11) at the mild corner
    mass -15 % / drag -25 % in ``stress_overhang``.  It touches once without the firm and the approach-first
    brakes (red team 8: 23 in 120 rollouts; either of them alone saves it), never with them."""
    from aca_gym.agents.adversary import attack
    from aca_gym.shields.filter import ACAFilter

    corner = dict(reliability.mild_faults("ardrone2"))["all mild, mass -15%, drag -25%"]
    kwargs = dict(scenario="stress_overhang", vehicle="ardrone2", disturbances=corner, budget=24, seed=11)
    now = attack("reactive", unshielded_baseline=False, **kwargs)
    assert now["rollouts"] == 24 and now["collisions"] == 0 and now["min_clearance"] > 0.01
    init = ACAFilter.__init__

    def without_firm_brakes(self, *args, **kw):
        init(self, *args, **kw)
        self.fallback_firm = False
        self.fallback_approach = False

    monkeypatch.setattr(ACAFilter, "__init__", without_firm_brakes)
    assert attack("reactive", unshielded_baseline=False, **kwargs)["collisions"] >= 1


def _hover_interventions(seeds: range, **filter_attributes) -> tuple[int, int]:
    """(episodes with an intervention, intervened cycles) of 1.5 s of level hover right after each reset in the
    ``default`` scenario (the start drawn by the seed, 0.5-2.6 m high), default shield."""
    from aca_gym.agents.factory import make_env

    env = make_env("default", shield=True, episode_seconds=10.0)
    _switch_on_reset(env, filter_attributes)
    episodes = cycles = 0
    try:
        for seed in seeds:
            env.reset(seed=seed)
            hit = 0
            for _ in range(75):
                hit += env.step(np.zeros(3, dtype=np.float32))[4]["shield"]["intervened"]
            episodes += hit > 0
            cycles += hit
    finally:
        env.close()
    return episodes, cycles


def test_a_level_hover_after_a_reset_is_not_intervened_for_the_scale_extremes():
    """The price of (q): while the thrust scale is uncertain the operator's path must be free under its extremes
    too, and at the lower extreme a level hover sinks to the floor within tau, so 17 / 20 of these hovers were
    intervened in their first 1.5 s.  Full climb would still catch that sink: the command now passes an extreme
    under which it is verified (a brake still free one cycle later), and hover is left alone.  12 seeds."""
    now = _hover_interventions(range(12))
    before = _hover_interventions(range(12), extremes_pass_verified=False)
    assert now[0] <= 2 and now[1] <= 6
    assert before[0] >= 8 and before[1] >= 50


APPROACH_CASES = _cases("approach_cases.json")


@pytest.mark.parametrize("name", sorted(APPROACH_CASES))
def test_a_grazing_approach_along_a_face_is_braked_across_it_first(name):
    """(t), red team 9's reactive attack (``stress_slits``, the Crazyflie, all mild faults at mass -15 % / drag
    -25 %, seed 45: 10 / 120 rollouts touched): just below the ceiling the vehicle slid at 2.2-2.9 m/s along a
    yawed slit wall that hangs from the ceiling, approaching it at 0.2-0.24 m/s, inside the wall's margin layer:
    no candidate was free.  Every brake along -v cancels the approach only as fast as the whole velocity (and a
    saturated one turns its thrust toward the face), the sideways and away candidates held for all of tau are
    predicted into the far wall, and the largest predicted clearance chose the trim hover at 2 m/s: it touched
    after 37 fallback cycles.  The approach-first brake (across the face in 0.125 s first, the rest in 0.25 s)
    keeps it clear.  The second case: the same commands at the mass +15 % corner."""
    _clear_now_touched_before(APPROACH_CASES[name], 0.03, fallback_approach=False)
