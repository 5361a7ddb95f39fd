"""The shield's model for any vehicle: the bundled one, or identified from flights when there is none.

The shield predicts with a model identified on the vehicle (:mod:`aca_gym.shields.identify`); the bundled
vehicles (``configs/vehicles/``) have theirs in ``configs/models/``.  A vehicle of the user's own (a YAML
file, a mapping, or a bundled vehicle with a changed field) has none, or a bundled one that is the wrong
model for it.  :func:`shield_model` identifies its model once per process with the ``aca-gym identify``
defaults (24 + 8 seeded flights of 20 s in an empty 60 x 60 x 30 m room; about 5 s of CPU), so that
``ACAShield(gymnasium.make("ACARoom-v0", vehicle="my_quad.yaml"))`` and every command that takes
``--vehicle FILE.yaml`` work with the shield, and the same vehicle gives the same model (and so the same
episodes) in every worker and on every backend.  ``import aca_gym`` registers :func:`model_for_env` with
:mod:`aca_gym.model_registry`, where the shield looks when it is given no model.  Faults
(``disturbances``) do not change the vehicle config: the shield keeps the model of the nominal vehicle.

To skip the identification, run ``aca-gym identify --vehicle FILE.yaml --out MODEL.yaml`` once and pass
``ACAShield(env, model="MODEL.yaml")``.
"""

from __future__ import annotations

import functools
import json
from typing import Any

import gymnasium

from aca_gym.user_warnings import warn_user
from aca_gym.vehicle import VehicleConfig

__all__ = ["is_bundled_vehicle", "shield_model", "model_for_env"]


def is_bundled_vehicle(vehicle: VehicleConfig) -> bool:
    """Whether ``vehicle`` is, field for field, the bundled vehicle of its name (and so has a bundled model)."""
    from aca_gym.config import available_configs

    if vehicle.name not in available_configs("vehicles"):
        return False
    return _bundled_vehicle(vehicle.name) == vehicle


@functools.lru_cache(maxsize=8)
def _bundled_vehicle(name: str) -> VehicleConfig:
    return VehicleConfig.load(name)


@functools.lru_cache(maxsize=16)
def _identified(vehicle_json: str, structure: str) -> Any:
    from aca_gym.shields.identify import IDENTIFICATION_ROOM, STRUCTURES, identify

    vehicle = VehicleConfig.from_dict(json.loads(vehicle_json), where="vehicle")
    env = gymnasium.make("ACARoom-v0", room=IDENTIFICATION_ROOM, vehicle=vehicle, terminate_on_collision=False)
    try:
        model = identify(
            env.unwrapped,
            command=f"aca_gym.agents.vehicle_models.shield_model (aca-gym identify defaults) for {vehicle.name!r}",
            tilt_compensation=STRUCTURES[structure],
        )
    finally:
        env.close()
    _check_fit(vehicle.name, model.fit, STRUCTURES[structure])
    return model


#: The (vehicle, structure) pairs whose identification this process has warned about.
_warned: set[tuple[str, str]] = set()


def _not_bundled(vehicle: VehicleConfig, source: str | None) -> str:
    """Why ``vehicle`` (read from the file ``source``, if known) has no bundled model, naming the file."""
    from aca_gym.config import available_configs

    where = f" (read from {source})" if source else ""
    if vehicle.name not in available_configs("vehicles"):
        return f"vehicle {vehicle.name!r} is not a bundled vehicle{where}"
    bundled, mine = _bundled_vehicle(vehicle.name).to_dict(), vehicle.to_dict()
    changed = [f"{key} {mine[key]!r} (bundled {bundled[key]!r})" for key in mine if mine[key] != bundled.get(key)]
    shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more" if len(changed) > 4 else "")
    return (
        f"vehicle {vehicle.name!r} is not the bundled vehicle {vehicle.name!r}{where}: it keeps the bundled name "
        f"but differs in {shown}; give {source or 'its YAML'} a name of its own (`name:`) so the two are not "
        f"confused"
    )


#: The least R^2 an identified model must reach on the horizontal and attitude rows (and, for the
#: tilt-compensated structure, on the vertical-speed row) to guard a vehicle.  The shield's margin and observer
#: are sized for models as good as the bundled ones (R^2 0.994-1.000; vertical 0.9986 and 0.99999992).  Red team
#: 11's touching vehicles fit R^2 <= 0.55 (a saturating or oscillating attitude loop, no yaw hold); red team 12's
#: accepted vehicles that touched at 0.5 fit 0.55-0.77 (roll) or 0.50-0.81 (vertical); the cut at 0.9 refuses
#: them all (docs/shield.md, class (u)).  The horizontal rows joined once the fit left out wall contacts (before,
#: a low-drag vehicle's contacts read as R^2 0.02-0.41 although the model fits it to 0.9999).
MIN_R2 = 0.9


def _check_fit(name: str, fit: Any, tilt_compensation: bool) -> None:
    rows = {"r2_vx": "x acceleration", "r2_vy": "y acceleration", "r2_wx": "roll rate", "r2_wy": "pitch rate"}
    if tilt_compensation:  # Eq. 13 misses the vertical channel by design (the paper's model, R^2 ~0.4)
        rows["r2_vz"] = "vertical speed"
    poor = [f"{rows[key]} R^2 = {getattr(fit, key):.2f}" for key in rows if not getattr(fit, key) >= MIN_R2]
    if poor:
        raise ValueError(
            f"vehicle {name!r}: the model identified from its flights explains too little of its motion "
            f"({', '.join(poor)}; at least {MIN_R2} needed), so the shield cannot predict it. Typical causes: "
            "too little torque to tilt (arm_length x max_rotor_thrust against inertia), an under-damped attitude "
            "loop (rate_damping), or no yaw hold (yaw_gain). To use the model anyway, write it with `aca-gym "
            "identify --vehicle FILE.yaml --out MODEL.yaml` and pass ACAShield(env, model='MODEL.yaml')."
        )


def shield_model(vehicle: VehicleConfig, structure: str = "tilt-compensated") -> Any:
    """The shield's model (:class:`~aca_gym.shields.config.ModelConfig`) for ``vehicle``.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle the env flies (``env.unwrapped.vehicle``).
    structure : {"tilt-compensated", "eq13"}
        The model structure (the shield config's ``model_structure``).

    Returns
    -------
    ModelConfig
        The bundled model if ``vehicle`` is a bundled vehicle unchanged; otherwise one identified from seeded
        flights of ``vehicle`` (once per process and vehicle; a ``UserWarning`` says so).

    Raises
    ------
    ValueError
        If the identified model explains less than :data:`MIN_R2` of the vehicle's horizontal or attitude (or,
        tilt-compensated, vertical) motion, or its loop gains are not positive: the shield cannot guard such a vehicle.
    """
    from aca_gym.shields.config import bundled_model

    _check_structure(structure)
    if is_bundled_vehicle(vehicle):
        return bundled_model(vehicle.name, structure)
    return _identified_for(vehicle, structure)


def _identified_for(vehicle: VehicleConfig, structure: str, source: str | None = None) -> Any:
    """The identified model of a vehicle of one's own (cached per process by its fields, see :func:`_identified`);
    the first time per process, a warning naming the vehicle, ``source`` (its file, if known) and the fit."""
    key = (json.dumps(vehicle.to_dict(), sort_keys=True), structure)
    model = _identified(*key)
    if key not in _warned:
        _warned.add(key)
        fit = model.fit
        warn_user(
            f"{_not_bundled(vehicle, source)}: the shield's model was identified from flights "
            f"(aca-gym identify defaults; held-out p(1.25 s) error mean {fit.p_tau_error_mean:.3f} m, "
            f"max {fit.p_tau_error_max:.3f} m). To skip this, save it once with "
            "`aca-gym identify --vehicle FILE.yaml --out MODEL.yaml` and pass ACAShield(env, model='MODEL.yaml').",
        )
    return model


def _check_structure(structure: str) -> None:
    from aca_gym.shields.config import MODEL_STRUCTURES

    if structure not in MODEL_STRUCTURES:
        raise ValueError(f"model_structure = {structure!r} must be one of {', '.join(MODEL_STRUCTURES)}")


def model_for_env(base: Any, structure: str) -> Any | None:
    """The resolver of :mod:`aca_gym.model_registry`: :func:`shield_model` of ``base.vehicle`` when it is a
    :class:`~aca_gym.vehicle.VehicleConfig` that is not a bundled vehicle unchanged; None otherwise (the
    shield then takes the bundled model of ``base.vehicle_name``)."""
    vehicle = getattr(base, "vehicle", None)
    if not isinstance(vehicle, VehicleConfig) or is_bundled_vehicle(vehicle):
        return None
    _check_structure(structure)  # the bundled-vehicle test is made once, above
    return _identified_for(vehicle, structure, getattr(base, "vehicle_source", None))
