"""Kept for compatibility: the training configs live in :mod:`aca_gym.agents.train_config`."""

from aca_gym.agents.train_config import *  # noqa: F403
from aca_gym.agents.train_config import __all__  # noqa: F401
