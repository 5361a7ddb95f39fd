"""Baseline safety filters, selectable like the ACA filter: ``ACAShield(env, config="stop"|"cp"|"cbf")``.

Each is an :class:`~aca_gym.shields.filter.ACAFilter` subclass with its own :meth:`decide`, so the wrapper,
the obstacle source, the prediction model, the weight R and the ``info["shield"]`` record are the ACA
filter's; only the rule that changes the command differs (docs/shield.md, "Baselines"):

``stop`` (:class:`StopFilter`)
    Brake to hover when the time to collision predicted under the command drops below ``stop_ttc``.
``cp`` (:class:`CPFilter`)
    PX4-style collision prevention: the command's velocity setpoint limited per range bin.
``cbf`` (:class:`CBFFilter`)
    The minimal change (in R) that keeps a second-order distance barrier, solved exactly.
"""

from __future__ import annotations

from aca_gym.shields.baselines.cbf import CBFFilter
from aca_gym.shields.baselines.common import BaselineFilter, brake_command
from aca_gym.shields.baselines.cp import CPFilter
from aca_gym.shields.baselines.stop import StopFilter
from aca_gym.shields.config import METHODS
from aca_gym.shields.filter import ACAFilter

__all__ = ["BaselineFilter", "StopFilter", "CPFilter", "CBFFilter", "brake_command", "filter_class"]

_CLASSES = {"aca": ACAFilter, "stop": StopFilter, "cp": CPFilter, "cbf": CBFFilter}


def filter_class(method: str) -> type[ACAFilter]:
    """The filter class of a :attr:`~aca_gym.shields.config.ShieldConfig.method` (one of ``METHODS``).

    Raises
    ------
    ValueError
        Naming ``method`` and the allowed values.
    """
    if method not in _CLASSES:
        raise ValueError(f"method = {method!r} must be one of {', '.join(METHODS)}")
    return _CLASSES[method]
