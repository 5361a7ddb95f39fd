"""The vehicle's parameters: body, rotors, aerodynamic drag, onboard controller gains and command limits.

Loaded from ``configs/vehicles/<name>.yaml`` (keys equal the fields of :class:`VehicleConfig`)::

    VehicleConfig.load("ardrone2")          # bundled name
    VehicleConfig.load("my_quad.yaml")      # or a path

The onboard controller (run at ``physics_hz``; docs/env.md, "The vehicle") is

    a_z      = g + vz_gain * (u1 - v_z) + k_drag * v_z     collective: T = mass * a_z / cos(tilt)
    alpha_xy = attitude_gain * (u - r_xy) - rate_damping * w_xy      (u = commanded roll, pitch)
    alpha_z  = -yaw_gain * r_z - yaw_rate_damping * w_z             (yaw held at 0)
    torque   = inertia * alpha

followed by motor mixing with per-rotor thrust limits ``[min_rotor_thrust, max_rotor_thrust]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from aca_gym.config import Config, param
from aca_gym.constants import CONTROL_HZ, GRAVITY
from aca_gym.sensor_config import SensorConfig, coerce_sensor

__all__ = ["VehicleConfig", "GRAVITY", "CONTROL_HZ"]

#: Largest tilt (rad) the diagonal command may reach (about 77 deg): beyond it the collective needed to hold
#: altitude grows past 4.5 x the weight.
_DIAGONAL_TILT_LIMIT = 1.35


@dataclass(frozen=True)
class VehicleConfig(Config):
    """A quadrotor in X configuration with a bounding sphere, flown by a velocity/attitude controller.

    Bundled: ``configs/vehicles/<name>.yaml``; ``VehicleConfig.load(None)`` loads ``ardrone2``.
    """

    config_kind: ClassVar[str | None] = "vehicles"
    default_config: ClassVar[str | None] = "ardrone2"

    name: str = param("ardrone2", doc="vehicle name; the shield loads configs/models/<name>.yaml")
    mass: float = param(0.42, unit="kg", low=0.0, low_open=True, high=100.0, doc="total mass")
    inertia: tuple[float, ...] = param(
        (0.0045, 0.0045, 0.0080),
        unit="kg m^2",
        low=0.0,
        low_open=True,
        length=3,
        doc="principal moments of inertia (Ixx, Iyy, Izz)",
    )
    radius: float = param(
        0.3, unit="m", low=0.0, low_open=True, high=5.0, doc="bounding sphere radius r (the collision shape)"
    )
    arm_length: float = param(
        0.18,
        unit="m",
        low=0.0,
        low_open=True,
        high=5.0,
        doc="distance from the centre to each rotor (X layout, rotors at 45 deg)",
    )
    max_rotor_thrust: float = param(2.2, unit="N", low=0.0, low_open=True, doc="upper thrust limit per rotor")
    min_rotor_thrust: float = param(0.0, unit="N", low=0.0, doc="lower thrust limit per rotor")
    yaw_torque_coefficient: float = param(
        0.016, unit="m", low=0.0, low_open=True, high=1.0, doc="rotor drag torque per unit thrust (N m / N)"
    )
    drag_coefficient: float = param(
        0.8, unit="1/s", low=0.0, high=100.0, doc="linear aerodynamic drag k_drag: force = -k_drag * mass * v"
    )
    vz_max: float = param(
        1.0, unit="m/s", low=0.0, low_open=True, high=20.0, doc="command limit of the desired vertical velocity u1"
    )
    tilt_max: float = param(
        0.4,
        unit="rad",
        low=0.0,
        low_open=True,
        high=0.95,
        doc="command limit of the desired roll u2 and pitch u3 (both at the limit tilt sqrt(2) x tilt_max)",
    )
    vz_gain: float = param(3.0, unit="1/s", low=0.0, low_open=True, doc="vertical velocity loop gain k_p1")
    attitude_gain: float = param(100.0, unit="1/s^2", low=0.0, low_open=True, doc="roll/pitch stiffness k_p2")
    rate_damping: float = param(16.0, unit="1/s", low=0.0, low_open=True, doc="roll/pitch rate damping k_d")
    yaw_gain: float = param(4.0, unit="1/s^2", low=0.0, doc="yaw stiffness (holds yaw at 0)")
    yaw_rate_damping: float = param(4.0, unit="1/s", low=0.0, low_open=True, doc="yaw rate damping k_p3")
    physics_hz: int = param(
        250, unit="Hz", low=50, high=5000, doc="physics and onboard-controller rate; an integer multiple of 50 Hz"
    )
    sensor: SensorConfig | None = param(
        None,
        convert=coerce_sensor,
        doc="on-board range sensor (aca_gym.sensor_config); used when the scenario names none; null: none",
    )

    def _validate(self) -> None:
        if self.physics_hz % CONTROL_HZ != 0:
            raise ValueError(
                f"VehicleConfig.physics_hz = {self.physics_hz} Hz must be an integer multiple of the "
                f"{CONTROL_HZ} Hz control rate (e.g. 250 or 500)"
            )
        if self.min_rotor_thrust >= self.max_rotor_thrust:
            raise ValueError(
                f"VehicleConfig.min_rotor_thrust = {self.min_rotor_thrust:g} N must be below "
                f"max_rotor_thrust = {self.max_rotor_thrust:g} N"
            )
        # Every command of the action space must be flyable without saturating the collective: the largest
        # tilt is the diagonal (roll = pitch = tilt_max, sqrt(2) tilt_max), and the vertical loop asks for
        # g + vz_gain vz_max from rest at full climb.  A vehicle short of that thrust cannot follow its own
        # commands (the attitude loop loses authority, yaw drifts), which no prediction model covers.
        diagonal = math.sqrt(2.0) * self.tilt_max
        if diagonal >= _DIAGONAL_TILT_LIMIT:
            raise ValueError(
                f"VehicleConfig.tilt_max = {self.tilt_max:g} rad is too large: with roll and pitch both at the "
                f"limit the vehicle tilts sqrt(2) x tilt_max = {diagonal:.3g} rad; tilt_max must be < "
                f"{_DIAGONAL_TILT_LIMIT / math.sqrt(2.0):.3g} rad"
            )
        needed = self.mass * (GRAVITY + self.vz_gain * self.vz_max) / math.cos(diagonal)
        if 4.0 * self.max_rotor_thrust < needed:
            raise ValueError(
                f"VehicleConfig.max_rotor_thrust = {self.max_rotor_thrust:g} N is too low: four rotors must give "
                f"the {needed:.3g} N of a full climb (vz_max = {self.vz_max:g} m/s, vz_gain = {self.vz_gain:g} "
                f"1/s) at the diagonal tilt sqrt(2) x tilt_max = {diagonal:.3g} rad, i.e. max_rotor_thrust >= "
                f"{needed / 4.0:.3g} N (or lower tilt_max, vz_max or vz_gain)"
            )
        if 4.0 * self.min_rotor_thrust > 0.9 * self.mass * GRAVITY:
            raise ValueError(
                f"VehicleConfig.min_rotor_thrust = {self.min_rotor_thrust:g} N is too high to descend: "
                f"it must be <= {0.9 * self.mass * GRAVITY / 4.0:.3g} N"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per 50 Hz control cycle."""
        return self.physics_hz // CONTROL_HZ

    @property
    def hover_thrust(self) -> float:
        """Total thrust (N) that holds a level hover."""
        return self.mass * GRAVITY

    @classmethod
    def load(cls, source: VehicleConfig | str | Path | Any = None) -> VehicleConfig:
        """A bundled vehicle (``ardrone2``, ``crazyflie``), a YAML file, a mapping or an instance
        (:meth:`Config.load`)."""
        return super().load(source)
