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

from pathlib import Path

import gymnasium
import numpy as np
import pytest

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.shield_config import ModelConfig, bundled_model
from aca_gym.shields import ACAShield
from aca_gym.shields.model import model_coefficients, rollout_positions

MODELS = Path(__file__).resolve().parents[2] / "configs" / "models"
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


def fly(room, vehicle, start, act, steps, model=None, disturbances=None) -> tuple[bool, float]:
    """(collided, least clearance in m) of a shielded scripted flight."""
    kwargs = {"disturbances": disturbances} if disturbances else {}
    env = gymnasium.make("ACARoom-v0", room=room, vehicle=vehicle, max_episode_steps=10**6, **kwargs)
    env = ACAShield(env, model=model) if model is not None else ACAShield(env)
    _, info = env.reset(seed=0, options={"position": list(start)})
    collided, least = False, info["clearance"]
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(act(k))
        collided |= bool(info["collision"])
        least = min(least, info["clearance"])
        if terminated or truncated:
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
