"""Kept for compatibility: the shield and model configs live in :mod:`aca_gym.shields.config`."""

from aca_gym.shields.config import *  # noqa: F403
from aca_gym.shields.config import __all__  # noqa: F401
