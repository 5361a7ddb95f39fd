"""Where the shield finds the model of an env's vehicle when it is given none.

:class:`~aca_gym.shields.ACAShield` predicts with a model identified on the vehicle.  Given no ``model``,
it asks the resolvers registered here, in order, and takes the first model one returns; if none does, the
bundled model of the env's ``vehicle_name`` (``configs/models/``).  ``import aca_gym`` registers one
resolver, :func:`aca_gym.agents.vehicle_models.model_for_env`: for an ``ACARoom-v0`` whose vehicle is not a
bundled one unchanged, it identifies the vehicle's model from seeded flights.  The shield itself never
imports the env or the agents; a resolver named as ``"module:function"`` is imported on its first use.

A resolver is ``resolver(base_env, structure) -> ModelConfig | None`` (``structure``: the shield config's
``model_structure``); None means "not mine".
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

__all__ = ["register_model_resolver", "resolve_model"]

Resolver = Callable[[Any, str], Any]
_RESOLVERS: list[str | Resolver] = []


def register_model_resolver(resolver: str | Resolver) -> None:
    """Add ``resolver`` (a callable, or ``"module:function"`` imported on first use) after those registered;
    registering the same one twice adds it once."""
    if not (callable(resolver) or (isinstance(resolver, str) and resolver.count(":") == 1)):
        raise TypeError(f"resolver must be a callable or a 'module:function' string, got {resolver!r}")
    if resolver not in _RESOLVERS:
        _RESOLVERS.append(resolver)


def _load(resolver: str | Resolver) -> Resolver:
    if callable(resolver):
        return resolver
    module, name = resolver.split(":")
    return getattr(importlib.import_module(module), name)


def resolve_model(base: Any, structure: str) -> Any | None:
    """The first model a registered resolver gives for the unwrapped env ``base``, or None."""
    for resolver in _RESOLVERS:
        model = _load(resolver)(base, structure)
        if model is not None:
            return model
    return None
