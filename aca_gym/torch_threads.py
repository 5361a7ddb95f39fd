"""A one-time warning when torch runs with more than one thread in a process that flies the env.

``aca-gym train`` calls ``torch.set_num_threads(1)`` before it builds the model: SB3's small MLPs train
fastest on one thread, and the env, the shield and the vector-env workers need the cores.  A user's own
training script gets torch's default (one thread per core) and trains several times slower; measured on
the 2-core build machine (SB3 PPO, ``make_vec_env``, shielded, 2 envs, ``benchmarks/torch_threads.py``):
728 fps at the default against 1,860 fps with one thread beside one other busy process, 89 against 1,653
fps under heavier load (issue 24), and 119 and 173 against 1,444 and 1,486 fps at load 1.4-3.7 (24 Dec).

:func:`check_torch_threads` runs on every env reset and costs a flag test once it has looked: the first
reset in a process that has imported torch checks ``torch.get_num_threads()`` and warns once
(:class:`TorchThreadsWarning`, at the user's line) if it is above 1.  It stays silent in child processes
(vector-env and backend workers, where torch does not train) and when the ``aca-gym`` command line runs,
which sets its own threads.  Silence it with ``warnings.filterwarnings("ignore",
category=TorchThreadsWarning)``.
"""

from __future__ import annotations

import multiprocessing
import os
import sys

from aca_gym.user_warnings import warn_user

__all__ = ["TorchThreadsWarning", "check_torch_threads"]

_looked = False


class TorchThreadsWarning(UserWarning):
    """torch trains with more than one thread beside the env (see :mod:`aca_gym.torch_threads`)."""


def _run_by_the_cli() -> bool:
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    if spec is not None and str(spec.name).startswith("aca_gym"):
        return True
    return os.path.basename(sys.argv[0] if sys.argv else "") == "aca-gym"


def check_torch_threads() -> bool:
    """Warn once per process if torch is imported and runs with more than one thread; whether it warned.

    Returns
    -------
    bool
        True if this call issued the warning.
    """
    global _looked
    if _looked or "torch" not in sys.modules:
        return False
    _looked = True
    if multiprocessing.parent_process() is not None or _run_by_the_cli():
        return False
    threads = int(sys.modules["torch"].get_num_threads())
    if threads <= 1:
        return False
    warn_user(
        f"torch runs with {threads} threads in this process (its default): SB3 trains several times slower "
        f"so beside the env and the shield (measured on 2 cores: PPO, shielded, 2 envs, 119-728 fps at the "
        f"default against 1,444-1,860 fps with one thread); call torch.set_num_threads(1) before training, as "
        f"`aca-gym train` does (docs/agents.md, 'Training from your own script')",
        TorchThreadsWarning,
    )
    return True
