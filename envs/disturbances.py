"""Faults applied in the env's step pipeline (:class:`aca_gym.disturbances.DisturbanceConfig`).

:class:`Disturbances` holds one env's faults and is called at four points of a control cycle:

1. :meth:`Disturbances.actuate` -- the physical command goes through a FIFO of ``latency_steps`` commands
   (refilled with hover commands, ``(0, 0, 0)``, on every reset), and the oldest one is actuated;
2. :meth:`Disturbances.begin_cycle` -- the gust is redrawn every ``gust_period`` (rounded to whole control
   cycles, at least one) and the external force ``wind + gust`` is written into :attr:`Disturbances.faults`;
3. the physics substeps use :func:`aca_gym.envs.vehicle.disturbed_wrench`'s law (through
   :func:`aca_gym.envs.substep.disturbed_substep`) with :attr:`Disturbances.faults`
   when :attr:`Disturbances.physical` (rotor gains ``thrust_scale``, times ``1 - motor_failure`` for
   ``failed_rotor``; drag ``drag_scale k_drag m``; the force) -- the body's mass is ``mass_scale m``
   (:attr:`Disturbances.body_mass`), while the onboard controller keeps the nominal mass ``m``;
4. :meth:`Disturbances.observe` -- the state that is shown (``env.state``, ``info["state"]``, the
   observation) is the true state plus Gaussian noise of ``state_noise`` std per group.

The gust: a horizontal force of uniform direction and a magnitude uniform in ``[0, gust]`` N, held for
``gust_period``.  The onboard controller (physics rate) and the collision check always use the true state.
Gusts and noise draw from a generator of their own, seeded from the reset seed, so that switching a fault
on leaves the room, start and goal drawn from the env's ``np_random`` unchanged.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from aca_gym.disturbances import DisturbanceConfig
from aca_gym.vehicle import VehicleConfig

__all__ = ["Disturbances"]

#: Spawn key that separates the faults' random stream from the env's own (``np_random``) for one seed.
_STREAM_KEY = 0x0FA17
#: Half width, in noise stds, by which the observation space is widened around a noisy state entry.
NOISE_BOUND_STDS = 10.0
_HOVER = (0.0, 0.0, 0.0)


class Disturbances:
    """One env's faults (see the module docstring).

    Parameters
    ----------
    config : DisturbanceConfig
        The faults; all off gives an env identical to one without disturbances.
    vehicle : VehicleConfig
        The nominal vehicle (mass in kg, drag coefficient in 1/s).
    control_dt : float
        Control cycle (s).
    """

    def __init__(self, config: DisturbanceConfig, vehicle: VehicleConfig, control_dt: float) -> None:
        self.config = config
        #: Whether any fault is on (False: the step pipeline skips every call into this object).
        self.active = config.active
        #: Whether the forces, rotor gains or drag differ from the nominal vehicle's.
        self.physical = (
            any(w != 0.0 for w in config.wind)
            or config.gust > 0.0
            or config.drag_scale != 1.0
            or config.thrust_scale != 1.0
            or config.motor_failure > 0.0
        )
        #: True mass (kg) of the simulated body.
        self.body_mass = vehicle.mass * config.mass_scale
        #: Std (12,) of the noise on ``[p (m), v (m/s), r (rad), w (rad/s)]``.
        self.noise_std = config.state_noise_std
        self.noisy = bool(np.any(self.noise_std > 0.0))
        gains = np.full(4, config.thrust_scale)
        gains[config.failed_rotor] *= 1.0 - config.motor_failure
        #: ``disturbed_wrench``'s fault vector (8,): rotor gains (4), drag (N s/m), external force (3, N).
        self.faults = np.concatenate(
            [gains, [config.drag_scale * vehicle.drag_coefficient * vehicle.mass], config.wind]
        )
        self._wind = np.array(config.wind, dtype=np.float64)
        self._gust_cycles = max(1, round(config.gust_period / control_dt))
        #: The gust's current force (N, world frame, horizontal).
        self.gust_force = np.zeros(3)
        self._queue: deque[tuple[float, float, float]] = deque()
        self._cycle = 0
        self._rng = np.random.default_rng()
        self._record = {key: tuple(v) if isinstance(v, list) else v for key, v in config.to_dict().items()}

    def reset(self, seed: int | None) -> None:
        """Start an episode: a new random stream when ``seed`` is given (else the stream goes on), hover
        commands in the latency FIFO, and the first gust."""
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_STREAM_KEY,)))
        self._queue = deque([_HOVER] * self.config.latency_steps)
        self._cycle = 0
        self._draw_gust()

    def actuate(self, command: tuple[float, float, float]) -> tuple[float, float, float]:
        """The command (vz m/s, roll rad, pitch rad) actuated this cycle: ``latency_steps`` cycles old."""
        if not self._queue:
            return command
        self._queue.append(command)
        return self._queue.popleft()

    def begin_cycle(self) -> None:
        """Advance one control cycle: when the gust's period is over, redraw it (and the external force)."""
        if self._cycle and self._cycle % self._gust_cycles == 0:
            self._draw_gust()
        self._cycle += 1

    def observe(self, true_state: np.ndarray, out: np.ndarray) -> None:
        """Write the shown state (12,) into ``out``: ``true_state`` plus the noise."""
        np.add(true_state, self._rng.standard_normal(12) * self.noise_std, out=out)

    def observation_margin(self) -> np.ndarray:
        """How far (12,) the shown state may leave the true state's bounds: ``NOISE_BOUND_STDS`` stds."""
        return NOISE_BOUND_STDS * self.noise_std

    def info(self) -> dict[str, Any]:
        """``info["disturbances"]``: the config (plain types) and the current gust force (N, (3,))."""
        return {"config": dict(self._record), "gust_force": self.gust_force.copy()}

    def _draw_gust(self) -> None:
        if self.config.gust > 0.0:
            angle = self._rng.uniform(0.0, 2.0 * math.pi)
            magnitude = self._rng.uniform(0.0, self.config.gust)
            self.gust_force[:] = (magnitude * math.cos(angle), magnitude * math.sin(angle), 0.0)
        np.add(self._wind, self.gust_force, out=self.faults[5:])
