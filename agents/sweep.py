"""``aca-gym sweep``: one :func:`~aca_gym.agents.training.train` run per seed, the seeds run side by side.

Each seed is an independent task (:mod:`aca_gym.agents.backends`: serial, spawned processes or Ray tasks)
that trains into ``out/seed_<k>/`` exactly as ``aca-gym train --seed k --out out/seed_<k>`` would
(``model.zip``, ``train_summary.json``, ``tb/``, checkpoints).  ``out/sweep_summary.json`` (atomic) holds the
per-seed summaries in seed order and, over the seeds, the mean and standard deviation of the collision
episodes during training, the final success rate and the fps.

Plain tasks, not Ray Tune: the sweep is a fixed grid of independent seeds with no early stopping, and
checkpoints and summaries are already ours (atomic, one folder per seed); docs/agents.md ("Scaling out")
says why in full.
"""

from __future__ import annotations

import shlex
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.agents.backends import Executor, MapInterrupted, check_backend
from aca_gym.atomic import check_output_path, write_json_atomic
from aca_gym.constants import ALGOS

__all__ = ["SweepTask", "train_seed", "sweep", "parse_seeds", "AGGREGATED"]

#: Summary keys averaged over the seeds in ``sweep_summary.json``.
AGGREGATED = ("collision_episodes_during_training", "success_rate_last_episodes", "intervention_rate", "fps")


@dataclass(frozen=True)
class SweepTask:
    """One seed's training run (the keyword arguments of :func:`~aca_gym.agents.training.train`)."""

    algo: str
    seed: int
    timesteps: int
    out: str
    shield: bool = True
    scenario: str = "default"
    config: str | None = None
    shield_config: str | None = None
    tau: float | None = None
    n_envs: int = 1
    command: str | None = None


def train_seed(task: SweepTask) -> dict[str, Any]:
    """Train one seed (in any process); its ``train_summary.json`` content."""
    from aca_gym.agents.training import train

    return train(
        algo=task.algo,
        timesteps=task.timesteps,
        out=task.out,
        shield=task.shield,
        scenario=task.scenario,
        seed=task.seed,
        n_envs=task.n_envs,
        config=task.config,
        tau=task.tau,
        shield_config=task.shield_config,
        progress=False,
        command=task.command,
    )


def _train_command(
    algo: str,
    timesteps: int,
    seed: int,
    out: Path,
    shield: bool,
    scenario: str,
    config: str | None,
    shield_config: str | None,
    tau: float | None,
) -> str:
    """The ``aca-gym train`` command line that reproduces one seed of a sweep (recorded in its summary)."""
    parts = ["aca-gym", "train", "--algo", algo, "--timesteps", str(timesteps), "--seed", str(seed)]
    parts += ["--out", str(out), "--scenario", scenario]
    if not shield:
        parts.append("--no-shield")
    if shield and shield_config is not None:
        parts += ["--shield", str(shield_config)]
    if shield and tau is not None:
        parts += ["--tau", repr(float(tau))]
    if config is not None:
        parts += ["--config", str(config)]
    return " ".join(shlex.quote(p) for p in parts)


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]``; ``"0-3"`` -> ``[0, 1, 2, 3]``; ValueError naming a bad or repeated seed."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part[1:]:
                low, high = (int(x) for x in part.split("-", 1))
                if high < low:
                    raise ValueError
                seeds.extend(range(low, high + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(f"--seeds: {part!r} is not a seed (integers >= 0: 0,1,2 or 0-4)") from None
    bad = [s for s in seeds if s < 0]
    if bad:
        raise ValueError(f"--seeds: {bad[0]} must be >= 0")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds: a seed is repeated in {text!r}")
    return seeds


def _aggregate(summaries: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    return {
        key: {
            "mean": float(np.mean([s[key] for s in summaries])),
            "std": float(np.std([s[key] for s in summaries])),
        }
        for key in AGGREGATED
    }


def sweep(
    *,
    algo: str,
    seeds: Sequence[int],
    timesteps: int,
    out: str | Path,
    shield: bool = True,
    scenario: str = "default",
    config: str | None = None,
    shield_config: str | None = None,
    tau: float | None = None,
    backend: str = "serial",
    address: str | None = None,
    jobs: int | None = None,
    on_seed: Callable[[int, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train one run per seed into ``out/seed_<k>/``; write and return ``out/sweep_summary.json``'s content.

    Parameters
    ----------
    algo : str
        ``ppo``, ``sac`` or ``td3``.
    seeds : sequence of int
        Distinct seeds >= 0, one training run each.
    timesteps : int
        Env steps per run (>= 1).
    backend, address, jobs
        Where the runs train (:mod:`aca_gym.agents.backends`); a run's result does not depend on it.
    on_seed : callable, optional
        Called as ``on_seed(seed, summary)`` as each run finishes (in seed order).

    Returns
    -------
    dict
        ``algo, shield, scenario, timesteps, seeds`` (finished, in order), ``runs`` (their summaries),
        ``aggregate`` (mean and std over the seeds of :data:`AGGREGATED`), ``interrupted``, ``backend``.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    seeds = [int(s) for s in seeds]
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct integers >= 0 (at least one), got {seeds!r}")
    if isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"timesteps must be an integer >= 1, got {timesteps!r}")
    check_backend(backend, address, jobs)
    out = check_output_path(out, folder=True)
    if shield:
        from aca_gym.numba_cache import announce_cold_cache

        announce_cold_cache()  # the inputs are good: say why the first run takes a minute longer
    tasks = [
        SweepTask(
            algo,
            s,
            timesteps,
            str(out / f"seed_{s}"),
            shield,
            scenario,
            config,
            shield_config,
            tau,
            command=_train_command(algo, timesteps, s, out / f"seed_{s}", shield, scenario, config, shield_config, tau),
        )
        for s in seeds
    ]
    done: list[dict[str, Any]] = []

    def finished(index: int, summary: dict[str, Any]) -> None:
        done.append(summary)
        if on_seed is not None:
            on_seed(tasks[index].seed, summary)
        if summary.get("interrupted") and backend == "serial":
            raise KeyboardInterrupt  # Ctrl-C stopped this run (saved); do not start the next seed

    interrupted = False
    try:
        with Executor(backend, address, jobs) as executor:
            executor.map(train_seed, tasks, on_result=finished)
    except MapInterrupted as exc:
        done, interrupted = list(exc.results), True
    except KeyboardInterrupt:
        interrupted = True
    result = {
        "algo": algo,
        "shield": bool(shield),
        "scenario": scenario,
        "timesteps": int(timesteps),
        "seeds": [int(s["seed"]) for s in done],
        "runs": done,
        "aggregate": _aggregate(done) if done else {},
        "interrupted": interrupted or any(s.get("interrupted") for s in done),
        "backend": backend,
    }
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "sweep_summary.json", result)
    return result
