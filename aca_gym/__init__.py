"""aca-gym: automatic collision avoidance for tele-operated quadrotors, as Gymnasium research software.

Importing this package registers ``ACARoom-v0`` (a string entry point: PyBullet is imported only when the
env is made).  See README.md, docs/api.md (the public API), docs/shield.md (the model and the filter)
and docs/env.md.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

from aca_gym.constants import CONTROL_DT, EPISODE_SECONDS  # noqa: F401  (re-exported: public names)
from aca_gym.model_registry import register_model_resolver
from aca_gym.numba_cache import use_versioned_cache

use_versioned_cache()  # before numba is imported: a cache folder per version of the compiled sources

if "ACARoom-v0" not in registry:
    # Without gymnasium's PassiveEnvChecker: it marks its one reset check done before calling reset, so after a
    # first reset that raised (a ValueError for bad options) the first step raised TypeError inside the checker
    # (gymnasium 1.4.0).  The env passes gymnasium's full ``check_env`` in the tests instead
    # (tests/envs/test_env_api.py); ``gymnasium.make(..., disable_env_checker=False)`` still adds the checker.
    register(
        id="ACARoom-v0",
        entry_point="aca_gym.envs.room_env:ACARoomEnv",
        max_episode_steps=int(round(EPISODE_SECONDS / CONTROL_DT)),
        disable_env_checker=True,
    )

# A vehicle of the user's own gets its shield model identified from flights (docs/shield.md, "Models").
register_model_resolver("aca_gym.agents.vehicle_models:model_for_env")
