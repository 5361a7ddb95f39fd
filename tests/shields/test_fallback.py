"""The compiled fallback (aca_gym.shields.fallback): per-axis braking rollouts and the one-call rating."""

import numpy as np
import pytest

from aca_gym.room import RoomConfig
from aca_gym.shield_config import ModelConfig, ShieldConfig
from aca_gym.shields.fallback import (
    EXTRA_DIRECTIONS,
    NO_TURNS,
    SIDEWAYS,
    braking_states,
    candidates,
    fallback_candidates,
    first_candidate,
    trim_tilt,
    unit_horizontal,
)
from aca_gym.shields.filter import ACAFilter
from aca_gym.shields.model import model_coefficients, rollout_states, with_bias

MODEL = ModelConfig(k_drag=0.3, k_p1=3.0, k_p2=100.0, k_p3=10.0, k_d=15.0)
LIMITS = np.array([1.0, 0.4, 0.4])


def _filter(room: RoomConfig) -> ACAFilter:
    f = ACAFilter(MODEL, ShieldConfig(), LIMITS, 0.3)
    f.set_source(room)
    return f


def _state(p, v) -> np.ndarray:
    x = np.zeros(12)
    x[:3], x[3:6] = p, v
    return x


def _held_until_reversed(state, command, coef, dt, n):
    """The horizontal-only rule the fallback had before the vertical axis got its own (a reference)."""
    states = rollout_states(state, command, coef, dt, n)
    v_h = state[3:5]
    accel = np.array([command[2], -command[1]])
    if float(v_h @ accel) < 0.0 and np.any(accel):
        reversed_at = np.flatnonzero(states[:, 3:5] @ v_h <= 0.0)
        if reversed_at.size:
            k = int(reversed_at[0])
            rest = rollout_states(states[k], np.array([command[0], 0.0, 0.0]), coef, dt, n - k)
            states = np.concatenate([states[:k], rest], axis=0)
    return states


COEF = model_coefficients(MODEL, True)


def test_vertical_brake_is_held_until_the_vertical_motion_stops_then_released():
    """(e): a full vertical brake against 1 m/s of climb, held for all of tau, reverses to nearly 1 m/s of descent;
    as the re-planning flies it, v_z stops at 0 and the vehicle holds that altitude."""
    x = _state([2.0, 2.0, 0.75], [0.0, 0.0, 1.0])
    u = np.array([-1.0, 0.0, 0.0])
    held = rollout_states(x, u, COEF, 0.02, 62)
    flown = braking_states(x, u, COEF, 0.02, 62)
    assert held[-1, 5] < -0.8  # the old prediction: back down at almost full speed
    assert flown[:, 5].min() > -0.05 and abs(flown[-1, 5]) < 0.02
    top = flown[:, 2].max()
    assert top < held[:, 2].max() + 1e-12 and flown[-1, 2] > top - 0.05  # stops, then stays up there
    k = int(np.argmax(held[:, 5] <= 0.0))
    np.testing.assert_array_equal(flown[:k], held[:k])  # the same flight until v_z reaches 0


@pytest.mark.parametrize("seed", range(4))
def test_without_vertical_braking_the_rollout_is_the_horizontal_rule_bit_for_bit(seed):
    """Where no command opposes the vertical velocity, the per-axis rule is the earlier horizontal rule exactly."""
    rng = np.random.default_rng(seed)
    for _ in range(25):
        x = _state(rng.uniform(1, 4, 3), np.r_[rng.uniform(-3, 3, 2), rng.uniform(-1, 1)])
        x[6:9] = rng.uniform(-0.3, 0.3, 3)
        u = rng.uniform(-1, 1, 3) * LIMITS
        u[0] = abs(u[0]) * np.sign(x[5]) if rng.random() < 0.5 else 0.0  # with or along the vertical motion
        np.testing.assert_array_equal(braking_states(x, u, COEF, 0.02, 62), _held_until_reversed(x, u, COEF, 0.02, 62))


def test_both_axes_braking_release_each_at_its_own_reversal():
    x = _state([3.0, 2.5, 1.5], [2.0, 0.0, -0.6])
    u = np.array([1.0, 0.0, -0.4])  # climb against the descent, pitch back against +x
    s = braking_states(x, u, COEF, 0.02, 62)
    k_z = int(np.argmax(s[:, 5] >= 0.0))
    k_x = int(np.argmax(s[:, 3] <= 0.0))
    assert 0 < k_z < k_x < 62  # the vertical stops first, the horizontal later, both within tau
    held = rollout_states(x, u, COEF, 0.02, 62)
    assert s[:, 5].max() < 0.05 < held[-1, 5]  # the climb command does not carry it upward
    assert s[-1, 3] > held[-1, 3] + 1.0  # levelled: only the attitude's lag carries it back (not the full tilt)
    assert abs(s[-1, 6]) < 0.05 and abs(s[-1, 7]) < 0.05


def test_a_climb_beside_a_horizontal_brake_is_released_with_the_brake():
    """(i): with ``tied`` a climb along the vertical motion (not a vertical brake) flies as held until the
    horizontal brake is levelled, then becomes hold altitude: the vehicle stops climbing instead of being
    predicted into the ceiling.  Without a horizontal brake the climb is held for all of tau."""
    x = _state([2.0, 2.0, 1.3], [1.5, 0.0, 1.0])
    u = np.array([1.0, 0.0, -0.4])  # full climb, pitch back against +x
    held = braking_states(x, u, COEF, 0.02, 62)
    tied = braking_states(x, u, COEF, 0.02, 62, True)
    k = int(np.argmax(held[:, 3] <= 0.0))
    assert 0 < k < 50
    np.testing.assert_array_equal(tied[: k + 1], held[: k + 1])  # the same flight until the brake is levelled
    assert held[-1, 5] > 0.9 and abs(tied[-1, 5]) < 0.2  # then hold altitude: v_z decays toward 0
    assert tied[-1, 2] < held[-1, 2] - 0.2
    level_climb = np.array([1.0, 0.0, 0.0])  # no horizontal brake: nothing to tie the climb to
    np.testing.assert_array_equal(
        braking_states(x, level_climb, COEF, 0.02, 62, True), braking_states(x, level_climb, COEF, 0.02, 62)
    )
    vertical_brake = np.array([-1.0, 0.0, -0.4])  # against v_z: the vertical rule, unchanged by ``tied``
    np.testing.assert_array_equal(
        braking_states(x, vertical_brake, COEF, 0.02, 62, True), braking_states(x, vertical_brake, COEF, 0.02, 62)
    )


@pytest.mark.parametrize("scale", [1.0, 0.9, 1.15])
def test_the_trim_tilt_holds_the_vehicle_at_rest_against_a_horizontal_bias(scale):
    """(h): at :func:`trim_tilt`, with hold altitude and the vertical loop settled, the thrust cancels a steady
    horizontal force (any thrust scale); a brake against that force released to the trim ends near rest,
    released to level the force carries the vehicle back.  Without a horizontal bias the trim is level, and
    the rollout is the level release bit for bit."""
    coef = with_bias(COEF, np.array([3.2, 0.0, 0.0, scale]))  # one axis: exact
    roll, pitch = trim_tilt(coef, 0.4)
    assert roll == 0.0 and -0.4 < pitch < 0.0  # thrust toward -x against the +x force
    x = _state([3.0, 2.5, 1.5], [0.0, 0.0, (scale - 1.0) * 9.81 / (scale * 3.0 - (scale - 1.0) * 0.3)])
    x[7] = pitch
    rest = rollout_states(x, np.array([0.0, roll, pitch]), coef, 0.02, 100)
    assert np.abs(rest[:, 3:6] - x[3:6]).max() < 1e-9
    x = _state([3.0, 2.5, 1.5], [-1.0, 0.0, 0.0])  # moving against the +x force, braked toward +x
    u = np.array([0.0, 0.0, 0.4])
    level = braking_states(x, u, coef, 0.02, 100)
    trimmed = braking_states(x, u, coef, 0.02, 100, False, 0.4)
    assert 0 < int(np.argmax(level[:, 3] >= 0.0)) < 50
    assert level[-1, 3] > 0.5 and trimmed[-1, 3] < 0.5 * level[-1, 3]  # levelled, blown back toward +x
    assert trimmed[-1, 0] < level[-1, 0] - 0.3
    two_axes = trim_tilt(with_bias(COEF, np.array([3.2, -1.0, 0.0, 1.0])), 0.4)
    assert two_axes[0] < 0.0 and two_axes[1] < 0.0  # thrust toward +y (roll < 0) against a -y force
    assert abs(trim_tilt(with_bias(COEF, np.array([50.0, 0.0, 0.0, 1.0])), 0.4)[1]) == 0.4  # clipped
    unbiased = with_bias(COEF, np.array([0.0, 0.0, 0.5, scale]))
    assert trim_tilt(unbiased, 0.4) == (0.0, 0.0)
    np.testing.assert_array_equal(
        braking_states(x, u, unbiased, 0.02, 62, True, 0.4), braking_states(x, u, unbiased, 0.02, 62)
    )


def _reference_choice(f: ACAFilter, state, command, last, normals):
    """The fallback's documented rule, in plain Python over the filter's own pieces."""
    commands, plans = f.brake_plans(state, normals)
    cands = list(commands) + ([last] if last is not None else [])
    plans = list(plans) + ([np.zeros(2)] if last is not None else [])
    away = f._hit_directions(normals)[0]
    rated = []
    for i, (c, plan) in enumerate(zip(cands, plans, strict=True)):
        states, path = f._predict_braking(state, c, plan, away)
        free = f._hit(path)[2] < 0
        clearance = np.inf if free else f.facets.clearance(path)
        du = c - command
        rated.append((not free, -clearance, float(du @ f.R @ du), i, c, states))
    rated.sort(key=lambda r: r[:4])
    for r in rated:
        if r[0]:
            break
        if f._brake_exists(r[5][1], normals):
            return r[4], r[5]
    return rated[0][4], rated[0][5]


@pytest.mark.parametrize("seed", range(3))
def test_compiled_rating_chooses_what_the_documented_rule_chooses(seed):
    """On random fast states near the walls and a box, the one compiled call picks the same candidate as the
    rule spelled out candidate by candidate (free, verified, least change; else the largest clearance)."""
    room = RoomConfig.from_dict(
        {"size": [6, 5, 3], "obstacles": [{"center": [3.0, 2.5, 1.0], "half_extents": [0.4, 0.4, 1.0], "yaw": 0.3}]}
    )
    f = _filter(room)
    rng = np.random.default_rng(seed)
    chosen_kinds = set()
    for _ in range(40):
        x = _state(rng.uniform([0.5, 0.5, 0.5], [5.5, 4.5, 2.5]), rng.uniform([-4, -4, -1], [4, 4, 1]))
        command = rng.uniform(-1, 1, 3) * LIMITS
        normals = [n / np.linalg.norm(n) for n in rng.normal(size=(int(rng.integers(0, 3)), 3))]
        last = rng.uniform(-1, 1, 3) * LIMITS if rng.random() < 0.5 else None
        got, path = f._fallback(x, command, last, normals)
        want, want_states = _reference_choice(f, x, command, last, normals)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(path, want_states[:, :3])
        chosen_kinds.add(bool(f._hit(path)[2] < 0))
    assert chosen_kinds == {True, False}  # both branches (a free choice, the largest clearance) were exercised


def test_candidates_turns_add_turned_full_tilt_directions():
    x = _state([3, 2.5, 1.5], [2.0, 0.0, 0.0])
    base = candidates(x, np.zeros(2), 0.0, LIMITS, NO_TURNS, False)
    rich = candidates(x, np.zeros(2), 0.0, LIMITS, EXTRA_DIRECTIONS, False)
    assert len(rich) > len(base)
    np.testing.assert_array_equal(rich[: len(base) - 1], base[:-1])  # the first choices keep their order
    assert all(np.max(np.abs(c[1:])) == pytest.approx(0.4) for c in rich if np.any(c[1:]))  # full tilt
    side = candidates(x, np.zeros(2), 0.0, LIMITS, SIDEWAYS, False)
    added = {tuple(np.round(c, 12) + 0.0) for c in side} - {tuple(c) for c in base}  # cos(pi/2) is 6e-17
    assert added == {(v, r, 0.0) for v in (0.0, 1.0, -1.0) for r in (-0.4, 0.4)}  # full roll: across +x


def test_corner_candidates_are_the_tilt_square_corners_and_brake_harder_at_an_oblique_velocity():
    """(f): at a velocity 25 deg off an axis the brake with full stick on the larger component only decelerates
    less along the velocity than the tilt square's corner in its quadrant (full stick on both axes)."""
    v = 4.0 * np.array([np.cos(np.radians(-65)), np.sin(np.radians(-65)), 0.0])  # the red team's pillar approach
    x = _state([3, 2.5, 1.5], v)
    plain = candidates(x, np.zeros(2), 0.0, LIMITS, NO_TURNS, False)
    with_corners = candidates(x, np.zeros(2), 0.0, LIMITS, NO_TURNS, True)
    np.testing.assert_array_equal(with_corners[: len(plain)], plain)  # the earlier ones first, in their order
    added = with_corners[len(plain) :]
    brake = plain[0]  # hold altitude, full tilt against the velocity on its larger component
    assert brake[1] == pytest.approx(-0.4) and abs(brake[2]) < 0.4  # roll full, pitch partial
    corner = np.array([0.0, -0.4, -0.4])  # thrust toward -x and +y: against v = (+, -)
    assert any(np.array_equal(c, corner) for c in added)
    assert all(np.all(np.abs(c[1:]) == 0.4) for c in added)  # corners only

    def along(u):  # velocity lost along the starting direction over 0.6 s
        return float(x[3:5] @ (x[3:5] - rollout_states(x, u, COEF, 0.02, 30)[-1, 3:5])) / np.linalg.norm(x[3:5])

    assert along(corner) > 1.1 * along(brake)
    # On an axis the corner is the full-stick brake itself (no second candidate).
    x_axis = _state([3, 2.5, 1.5], [2.0, 0.0, 0.0])
    assert len(candidates(x_axis, np.zeros(2), 0.0, LIMITS, NO_TURNS, True)) == len(
        candidates(x_axis, np.zeros(2), 0.0, LIMITS, NO_TURNS, False)
    )


def test_the_fallback_choice_does_not_hang_on_the_sign_of_a_noise_level_vertical_velocity():
    """(g): a heavier vehicle holding low above the floor while braking toward a wall flips v_z by +-1-3 cm/s each
    cycle.  With only the "brake against v_z" of the moment, every other cycle had no climb among the candidates
    and the fallback levelled instead of braking; the horizontal brake must be the same for v_z = +-1 cm/s, and
    each choice's predicted path must keep out of the floor's margin layer.

    With the fallback before class (p) the whole command was the same (the gentle brake at the vertical trim,
    a climb).  Since (p) the gentle brake is predicted as it is flown (no overshoot), and at v_z = +1 cm/s the
    pilot's own full descent beside it is predicted free: it opposes v_z, so it is a vertical brake released
    to the trim within the first cycle (predicted least floor clearance +6.3 cm).  The vertical part may then
    differ with the sign; the earlier switches still give one command."""
    room = RoomConfig.from_dict({"size": [6, 5, 3]})
    wall = [np.array([1.0, 0.0, 0.0])]  # the hit normals: the wall only (the floor is hit too, but later)
    for replanned in (True, False):
        f = _filter(room)
        f.fallback_gentle_replanned = replanned
        f.coef = with_bias(f.coef, np.array([0.0, 0.0, -1.5]))  # the observer's estimate for a 15 % heavier vehicle
        chosen = []
        for vz in (0.01, -0.01):
            x = _state([0.95, 2.5, 0.42], [-1.5, 0.0, vz])
            command = np.array([-1.0, 0.0, -0.4])  # full descent toward the floor, full tilt toward the wall
            applied, path = f._fallback(x, command, None, wall)
            chosen.append(applied)
            assert path[:, 2].min() - f.robot_radius > f.config.margin  # out of the floor's layer
        np.testing.assert_array_equal(chosen[0][1:], chosen[1][1:])
        assert chosen[0][2] > 0.0 and chosen[1][0] > 0.0  # brakes against -x; climbs at v_z = -1 cm/s
        if not replanned:
            np.testing.assert_array_equal(chosen[0], chosen[1])


@pytest.mark.parametrize("scale, dz", [(1.15, 0.0), (0.9, 0.0), (1.0, 0.4), (1.1, -0.3)])
def test_the_vertical_trim_holds_the_vehicle_at_rest_where_hold_altitude_drifts(scale, dz):
    """(n): at :func:`vertical_trim` the level model holds v_z = 0 against a thrust scale and a vertical bias,
    where hold altitude (u = 0) drifts; a vertical brake released to it stays near the height where it stopped,
    released to hold altitude it drifts on.  Without a scale error or bias the trim is exactly 0 (the release
    is the earlier one bit for bit), and it is clipped to the limit."""
    from aca_gym.shields.fallback import vertical_trim

    coef = with_bias(COEF, np.array([0.0, 0.0, dz, scale]))
    u = vertical_trim(coef, 1.0)
    at_rest = _state([3.0, 2.5, 1.5], [0.0, 0.0, 0.0])
    held = rollout_states(at_rest, np.array([u, 0.0, 0.0]), coef, 0.02, 100)
    drifted = rollout_states(at_rest, np.array([0.0, 0.0, 0.0]), coef, 0.02, 100)
    assert np.abs(held[:, 5]).max() < 1e-9 and abs(drifted[-1, 2] - 1.5) > 0.05
    falling = _state([3.0, 2.5, 1.5], [0.0, 0.0, -0.8])
    brake = np.array([1.0, 0.0, 0.0])
    to_trim = braking_states(falling, brake, coef, 0.02, 100, False, 0.0, 1.0)
    to_hold = braking_states(falling, brake, coef, 0.02, 100)
    stopped = int(np.argmax(to_trim[:, 5] >= 0.0))
    assert 0 < stopped < 50
    assert abs(to_trim[-1, 2] - to_trim[stopped, 2]) < 0.02 < abs(to_hold[-1, 2] - to_hold[stopped, 2])
    assert vertical_trim(with_bias(COEF, np.array([0.0, 0.0, 0.0, 1.0])), 1.0) == 0.0
    assert abs(vertical_trim(with_bias(COEF, np.array([0.0, 0.0, 0.0, 2.0])), 1.0)) == 1.0  # clipped
    np.testing.assert_array_equal(
        braking_states(falling, brake, COEF, 0.02, 62, False, 0.0, 1.0), braking_states(falling, brake, COEF, 0.02, 62)
    )


def test_the_approach_first_brake_cancels_a_grazing_approach_before_the_rest():
    """(t): moving 2.35 m/s along a face and 0.24 m/s toward it, a re-planned brake along -v saturates in the
    tilt square, which turns its thrust: the approach even speeds up (to 0.36 m/s) and it goes 20 cm toward the
    face.  The approach-first brake cancels the approach first (in 0.32 s: its 0.125 s time constant, the
    attitude's lag and the full tilt it needs) and then the rest: 4.7 cm.  Without a direction it is the plain
    re-planned brake, bit for bit."""
    from aca_gym.shields.fallback import APPROACH_BRAKE, gentle_brake_states, gentle_brake_tilt

    away = np.array([np.sin(0.44), np.cos(0.44)])  # unit, horizontal: out of the face
    along = np.array([-away[1], away[0]])
    x = _state([3.0, 2.5, 1.5], [*(2.35 * along - 0.24 * away), 0.0])
    tangential, normal = APPROACH_BRAKE
    first = gentle_brake_states(x, 0.0, COEF, 0.02, 60, 0.4, 0.0, tangential, normal, away[0], away[1])
    plain = gentle_brake_states(x, 0.0, COEF, 0.02, 60, 0.4, 0.0, tangential)
    approach_first, approach_plain = first[:, 3:5] @ away, plain[:, 3:5] @ away
    stopped = int(np.argmax(approach_first >= 0.0))
    assert 0 < stopped <= 20  # within 0.4 s
    assert approach_plain[stopped] < -0.24  # the plain brake approaches faster by then than at the start
    depth_first = float(((first[:, :2] - x[:2]) @ away).min())
    depth_plain = float(((plain[:, :2] - x[:2]) @ away).min())
    assert depth_plain < 3.0 * depth_first < 0.0  # it goes less than a third as deep toward the face
    assert abs(first[-1, 3]) < 0.1 and abs(first[-1, 4]) < 0.1  # and then it stops
    np.testing.assert_array_equal(
        gentle_brake_states(x, 0.0, COEF, 0.02, 60, 0.4, 0.0, tangential, normal, 0.0, 0.0), plain
    )
    roll, pitch = gentle_brake_tilt(x, COEF, 0.4, tangential, normal, away[0], away[1])
    assert abs(roll) <= 0.4 and abs(pitch) <= 0.4


@pytest.mark.parametrize("seed", range(2))
def test_first_candidate_is_the_first_row_of_every_candidate_set(seed):
    """``_brake_exists`` tries ``first_candidate`` before it builds the set: it must be the set's first row (a plan
    of (0, 0)) for any velocity, hit direction, escape and switches, from rest included."""
    rng = np.random.default_rng(seed)
    coef = with_bias(COEF, np.array([0.3, -0.2, 0.1, 1.05]))
    brake_times = ACAFilter(MODEL, ShieldConfig(), LIMITS, 0.3).brake_times()  # gentle, firm and approach-first
    assert brake_times.shape[0] == 4
    for i in range(60):
        v = np.zeros(3) if i % 10 == 0 else rng.uniform(-4, 4, 3)
        x = _state(rng.uniform([0.5, 0.5, 0.5], [5.5, 4.5, 2.5]), v)
        away = np.array(unit_horizontal(*rng.normal(size=2))) if rng.random() < 0.7 else np.zeros(2)
        escape = float(rng.choice([0.0, 1.0, -1.0]))
        turns = [NO_TURNS, SIDEWAYS, EXTRA_DIRECTIONS][i % 3]
        first = first_candidate(x, LIMITS)
        for corners in (False, True):
            np.testing.assert_array_equal(first, candidates(x, away, escape, LIMITS, turns, corners)[0])
            cands, plans = fallback_candidates(x, away, escape, LIMITS, turns, corners, brake_times, coef, True)
            np.testing.assert_array_equal(first, cands[0])
            np.testing.assert_array_equal(plans[0], np.zeros(2))
