"""The settings the default method accepts: each one measured safe, every other one refused with the range.

The default method is the ACA filter with the verified braking fallback (``method: aca``, ``fallback: brake``).
Its horizon tau and margin were swept on the reckless battery (``python benchmarks/reliability.py --parts
settings``; docs/shield.md, "Safe settings") and in a 40 m hall where the vehicle reaches its top speed before the
far wall (the ``dash`` cells of that part), with the mild faults.  Within the ranges below no flight collided.
Outside them some did: tau 0.5 s 13 / 143 AR.Drone and 20 / 143 Crazyflie battery episodes; tau 0.6 s 1 / 143;
tau 1.0 s 7 / 48 Crazyflie dashes at 8-11 m/s (shorter horizons see a brake from top speed too late).  The
margin's lower end keeps the mild fault set clean too (1 cm of position noise, a cycle of latency, mass and drag
errors): in rooms with boxes at the critical gaps 0.02 m grazed once in 352 AR.Drone episodes under it, 0.05 m
never; margin 0 grazes without faults (least clearance 0.000 m).  Above 0.3 m a low room has no free space left.
The disturbance observer (on, all three axes) is part of the method: without it, or on z alone, the mild faults
carry a dash into the wall (6 / 6 and 2 / 6).  Such a variant (an ablation) is flown with a warning that it is no
longer the default method and carries no guarantee.  A setting of the default method outside the ranges is
refused with this reason, never raised or clipped.

Two rules make the least horizon of a vehicle:

* the measured one, :data:`SAFE_TAU` (the same on both bundled vehicles), for every vehicle;
* ``horizon_per_half_rise`` x the half-rise time of the model's tilt: a brake acts only as its tilt builds up,
  so a slower attitude loop than the bundled vehicles' needs a longer horizon (docs/shield.md, "A vehicle of
  one's own").

Other methods (the paper's literal filter, ``fallback: last``, and the baselines) promise no such thing; they
keep only the second rule, which ``horizon_per_half_rise: 0`` switches off (the paper's tau sweep of Fig. 4).
"""

from __future__ import annotations

import math

from aca_gym.shields.config import MAX_TAU, ModelConfig, ShieldConfig
from aca_gym.shields.model import tilt_half_rise_time
from aca_gym.user_warnings import warn_user

__all__ = ["SAFE_TAU", "SAFE_MARGIN", "is_guaranteed", "least_tau", "check_settings"]

#: s: the horizons measured safe for the default method on both bundled vehicles (lower and upper end).
SAFE_TAU = (1.25, 5.0)
#: m: the margins measured safe for the default method on both bundled vehicles (lower and upper end).
SAFE_MARGIN = (0.05, 0.3)


def is_guaranteed(config: ShieldConfig) -> bool:
    """Whether ``config`` is the default method (the ACA filter with the verified braking fallback and the
    disturbance observer on all three axes), whose accepted settings are each measured safe."""
    return (
        config.method == "aca"
        and config.fallback == "brake"
        and config.disturbance_observer
        and config.observer_axes == "xyz"
    )


def least_tau(config: ShieldConfig, model: ModelConfig) -> float:
    """The least tau (s, rounded up to 0.01 s) that ``config`` accepts for a vehicle of ``model``."""
    floor = config.horizon_per_half_rise * tilt_half_rise_time(model.k_p2, model.k_d)
    if is_guaranteed(config):
        floor = max(floor, SAFE_TAU[0])
    return math.ceil(floor * 100.0 - 1e-9) / 100.0


def check_settings(config: ShieldConfig, model: ModelConfig) -> None:
    """Refuse a tau or margin outside the range that ``config``'s method keeps safe for ``model``'s vehicle.

    Raises
    ------
    ValueError
        Naming the field, its value, the vehicle and the accepted range (and what to use instead).
    """
    vehicle = model.vehicle
    if config.method == "aca" and config.fallback == "brake" and not is_guaranteed(config):
        field, value = (
            ("disturbance_observer", config.disturbance_observer)
            if not config.disturbance_observer
            else ("observer_axes", config.observer_axes)
        )
        warn_user(
            f"{field} = {value!r} leaves the default method, which needs the disturbance observer on all three "
            "axes: no setting of this variant is measured safe (under the mild faults a dash at top speed reaches "
            "the wall; docs/shield.md, 'Safe settings'), and its tau and margin are not held to the safe ranges"
        )
    lowest = least_tau(config, model)
    highest = SAFE_TAU[1] if is_guaranteed(config) else MAX_TAU
    if lowest > highest:
        raise ValueError(
            f"horizon_per_half_rise = {config.horizon_per_half_rise:g} x the half-rise time of the tilt of vehicle "
            f"{vehicle!r} asks for tau >= {lowest:g} s, beyond the accepted range (0, {highest:g}] s: lower "
            "horizon_per_half_rise (0 takes tau as given, with no guarantee)"
        )
    if not lowest <= config.tau <= highest:
        if is_guaranteed(config):
            why = (
                "the horizons that the default method keeps safe (shorter ones see a brake too late, longer ones "
                "are not measured safe; docs/shield.md, 'Safe settings'); config='paper' flies the paper's "
                "literal filter at any tau, with no guarantee"
            )
        else:
            why = (
                f"the horizons that the {config.method} method accepts: at least horizon_per_half_rise = "
                f"{config.horizon_per_half_rise:g} half-rise times of the vehicle's tilt (a shorter horizon sees a "
                "brake too late; 0 takes tau as given)"
            )
        raise ValueError(
            f"tau = {config.tau:g} s lies outside [{lowest:g}, {highest:g}] s for vehicle {vehicle!r}, {why}"
        )
    if is_guaranteed(config) and not SAFE_MARGIN[0] <= config.margin <= SAFE_MARGIN[1]:
        raise ValueError(
            f"margin = {config.margin:g} m lies outside [{SAFE_MARGIN[0]:g}, {SAFE_MARGIN[1]:g}] m, the margins "
            "that the default method keeps safe: below, the state noise and latency of the mild fault set carry the "
            "flight onto the surface (margin 0: least clearance 0.000 m on the reckless battery; docs/shield.md, "
            "'Safe settings')"
        )
