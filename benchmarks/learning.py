"""Learning under each shield: PPO and SAC, several seeds, five arms; a table into docs/results.md.

Arms (each trained ``--seeds`` times per algorithm and scenario, then evaluated on the same held-out seeds
with and without its shield):

``unshielded``        trained without a shield; deployed without it
``shielded``          trained behind the ACA shield (``default``); deployed with it
``shielded+penalty``  as ``shielded`` with ``intervention_penalty`` lambda (reward -= lambda du^T R du)
``train-only``        the ``shielded`` models deployed *without* the shield (no extra training: the same runs)
``baseline:<name>``   trained and deployed behind the baseline shield ``--baseline`` (``cbf`` by default; pick
                      the best one from ``aca-gym compare``)

Two further arms, not in the default set (``--arms``), try the other learner-side options of the train config
(docs/agents.md, "Learner-side options"):

``shielded+executed`` as ``shielded`` with ``stored_action: executed`` (the replay buffer holds the shield's
                      executed action); off-policy only: skipped for PPO, whose ratio needs the proposed action
``shielded+end``      as ``shielded`` with ``end_on_intervention: true`` (an episode ends on the first
                      intervention)

Columns: final success (mean +- std over seeds, under the arm's deployment), collision episodes during
training (mean +- std), |du| per control step during training, success at evaluation with and without
the shield.  Learning curves (``safety/success_rate`` of the training episodes, mean over seeds) go to
``--plots``.  What an off-policy learner stores: the train config's ``stored_action``; every arm but
``shielded+executed`` keeps SB3's default, the *proposed* action (the one passed to ``step``).

Budget.  The full size is 2 algorithms x 2 scenarios (default, cluttered) x 5 seeds x 4 trained arms = 80
runs of ``--timesteps`` agent decisions (defaults: SAC 30,000 decisions = 150,000 control steps at its
action repeat 5, PPO 60,000).  Measured on this 2-core machine (shared): SAC learns at about 65 decisions/s
once its updates start (4,000 decisions, shielded: 49 s), so one 30,000-decision run is about 8 min; PPO
runs at about 860 decisions/s (4,096: 4.8 s), about 1.5 min per 60,000 with its evaluation.  The full
table is therefore about 6 hours serial, about 3 hours with ``--jobs 2``; ``--tiny`` (1 seed, ``default``,
600 decisions, 3 evaluation episodes) is a smoke run that separates nothing: with ``--arms all`` (11 runs:
6 trained arms for SAC, 5 for PPO) it took 1.9 min wall at a load of about 5 (34 s of CPU), under ``nice``.
At that budget PPO at 50 Hz does not learn the task (docs/agents.md) and the arms cannot be separated for
it; the table says so where the spread over seeds covers the differences.

Usage::

    python benchmarks/learning.py --jobs 2                          # the full size (hours)
    python benchmarks/learning.py --tiny --out /tmp/learning.md     # a smoke run of the default arms
    python benchmarks/learning.py --tiny --arms all --out /tmp/l.md  # ... of every arm

Each run's result goes to ``<workdir>/<run>/result.json`` (atomically) when the run ends; started again
with the same ``--workdir``, the benchmark reuses the runs already done, so an interrupted table resumes.
``--timesteps`` is one count or one per algorithm (``sac=10000,ppo=30000``).

Writes the section between ``<!-- learning:begin -->`` and ``<!-- learning:end -->`` of ``--out``
(docs/results.md by default; appended if absent), atomically; ``--json`` also writes the raw runs.
"""

from __future__ import annotations

import argparse
import multiprocessing
import shlex
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- learning:begin -->", "<!-- learning:end -->"
EVAL_SEED = 100_000  # held-out evaluation seeds start here (training resets draw from the run's own seed)


@dataclass(frozen=True)
class Run:
    """One training run and its evaluation."""

    algo: str
    scenario: str
    arm: str
    seed: int
    timesteps: int
    shield: str | None
    penalty: float
    overrides: tuple[tuple[str, Any], ...]  # train-config fields (stored_action, end_on_intervention)
    eval_episodes: int
    episode_seconds: float | None
    folder: str


def _tb_curve(folder: Path) -> list[tuple[int, float]]:
    """(step, safety/success_rate) of a run's TensorBoard log; empty if none was logged."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: list[tuple[int, float]] = []
    for events in sorted(folder.glob("tb/**/events.out.tfevents.*")):
        acc = EventAccumulator(str(events))
        acc.Reload()
        if "safety/success_rate" in acc.Tags().get("scalars", []):
            points += [(int(e.step), float(e.value)) for e in acc.Scalars("safety/success_rate")]
    return sorted(points)


RESULT_FILE = "result.json"  # one run's result, in its folder: what a resumed benchmark reuses


def train_and_evaluate(run: Run) -> dict[str, Any]:
    """Train one arm's model, evaluate it with and without its shield on the held-out seeds.

    The result is written atomically to ``<run.folder>/result.json`` as soon as the run ends; a run whose
    folder already holds the result of the same :class:`Run` is not trained again (``--workdir`` of an
    interrupted benchmark resumes it).
    """
    import json

    from aca_gym.atomic import write_json_atomic

    out = Path(run.folder)
    stored = out / RESULT_FILE
    if stored.exists():
        previous = json.loads(stored.read_text(encoding="utf-8"))
        if previous.get("run") == json.loads(json.dumps(run.__dict__)):
            print(f"learning: {out.name}: reused {stored}", file=sys.stderr, flush=True)
            return previous
    result = _train_and_evaluate(run)
    write_json_atomic(stored, result)
    print(
        f"learning: {out.name}: {result['wall_s']:.0f} s, success on/off "
        f"{result['success_with_shield']:.2f}/{result['success_without_shield']:.2f}",
        file=sys.stderr,
        flush=True,
    )
    return result


def _train_and_evaluate(run: Run) -> dict[str, Any]:
    from aca_gym.agents.runs import evaluate_runs
    from aca_gym.agents.training import train

    out = Path(run.folder)
    summary = train(
        algo=run.algo,
        timesteps=run.timesteps,
        out=out,
        shield=run.shield is not None,
        scenario=run.scenario,
        seed=run.seed,
        intervention_penalty=run.penalty if run.shield is not None else None,
        shield_config=run.shield,
        command=f"benchmarks/learning.py run {shlex.quote(str(run))}",
        config_overrides=dict(run.overrides),
    )
    runs, _ = evaluate_runs(
        str(out / "model.zip"),
        episodes=run.eval_episodes,
        seed=EVAL_SEED,
        scenario=run.scenario,
        shields=(True, False),
        shield_config=run.shield or "default",
        algo=run.algo,
        episode_seconds=run.episode_seconds,
    )
    return {
        "run": run.__dict__,
        "collision_episodes_during_training": summary["collision_episodes_during_training"],
        "training_episodes": summary["episodes"],
        "delta_u_norm_during_training": summary["delta_u_norm_mean"],
        "episodes_ended_on_intervention": summary["episodes_ended_on_intervention"],
        "wall_s": summary["wall_s"],
        "success_with_shield": runs[0]["success_rate"],
        "success_without_shield": runs[1]["success_rate"],
        "collisions_with_shield": runs[0]["collision_episodes"],
        "collisions_without_shield": runs[1]["collision_episodes"],
        "curve": _tb_curve(out),
    }


def _mean_std(values: list[float], digits: int = 2) -> str:
    """``mean +- std`` (sample std over seeds; 0 for one seed)."""
    import numpy as np

    arr = np.asarray(values, dtype=np.float64)
    std = arr.std(ddof=1) if arr.size > 1 else 0.0
    return f"{arr.mean():.{digits}f} +- {std:.{digits}f}"


def _table(results: list[dict[str, Any]], arms: list[str]) -> list[str]:
    """Markdown rows: one per (algo, scenario, arm), over seeds."""
    lines = [
        "| algo | scenario | arm | seeds | final success | collisions in training | |du| in training | "
        "success, shield on | success, shield off |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    keys = sorted({(r["run"]["algo"], r["run"]["scenario"]) for r in results})
    for algo, scenario in keys:
        for arm in arms:
            mine = [r for r in results if (r["run"]["algo"], r["run"]["scenario"], r["arm"]) == (algo, scenario, arm)]
            if not mine:
                continue
            deployed_with = arm not in ("unshielded", "train-only")
            final = [r["success_with_shield" if deployed_with else "success_without_shield"] for r in mine]
            lines.append(
                f"| {algo} | {scenario} | {arm} | {len(mine)} | {_mean_std(final)} | "
                f"{_mean_std([r['collision_episodes_during_training'] for r in mine])} | "
                f"{_mean_std([r['delta_u_norm_during_training'] for r in mine], 3)} | "
                f"{_mean_std([r['success_with_shield'] for r in mine])} | "
                f"{_mean_std([r['success_without_shield'] for r in mine])} |"
            )
    return lines


def _plot(results: list[dict[str, Any]], arms: list[str], folder: Path) -> list[Path]:
    """One PNG per (algo, scenario): training success rate vs agent steps, mean over seeds per arm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from aca_gym.atomic import atomic_path

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for algo, scenario in sorted({(r["run"]["algo"], r["run"]["scenario"]) for r in results}):
        fig, ax = plt.subplots(figsize=(6.0, 3.5))
        for arm in arms:
            curves = [
                r["curve"]
                for r in results
                if (r["run"]["algo"], r["run"]["scenario"], r["arm"]) == (algo, scenario, arm) and r["curve"]
            ]
            if not curves or arm == "train-only":
                continue
            grid = np.unique(np.concatenate([[p[0] for p in c] for c in curves]))
            mean = np.mean([np.interp(grid, [p[0] for p in c], [p[1] for p in c]) for c in curves], axis=0)
            ax.plot(grid, mean, label=arm)
        ax.set_xlabel("agent steps")
        ax.set_ylabel("training success rate")
        ax.set_title(f"{algo} on {scenario}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = folder / f"learning_{algo}_{scenario}.png"
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def _write_section(target: Path, section: list[str]) -> None:
    """Replace (or append) the learning section of ``target`` atomically."""
    from aca_gym.atomic import write_text_atomic

    block = "\n".join([BEGIN, *section, END])
    text = target.read_text(encoding="utf-8") if target.exists() else ""
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = (text.rstrip() + "\n\n" if text else "") + block + "\n"
    write_text_atomic(target, text)


#: The issue's arms, in table order (``baseline`` stands for ``baseline:<--baseline>``).
DEFAULT_ARMS = ("unshielded", "shielded", "shielded+penalty", "train-only", "baseline")
#: Further arms for the other learner-side options of the train config.
EXTRA_ARMS = ("shielded+executed", "shielded+end")


def _arms(
    text: str, baseline: str, penalty: float
) -> tuple[list[str], dict[str, tuple[str | None, float, tuple[tuple[str, Any], ...]]]]:
    """The table's arms in order, and the trained ones: arm -> (shield config, penalty, train-config overrides)."""
    names = list(DEFAULT_ARMS + EXTRA_ARMS) if text == "all" else [a.strip() for a in text.split(",") if a.strip()]
    known = DEFAULT_ARMS + EXTRA_ARMS
    for name in names:
        if name not in known:
            raise ValueError(f"--arms: unknown arm {name!r}; known: {', '.join(known)}, all")
    if "train-only" in names and "shielded" not in names:
        raise ValueError("--arms: train-only deploys the shielded models without the shield; add shielded")
    catalogue = {
        "unshielded": (None, 0.0, ()),
        "shielded": ("default", 0.0, ()),
        "shielded+penalty": ("default", penalty, ()),
        "baseline": (baseline, 0.0, ()),
        "shielded+executed": ("default", 0.0, (("stored_action", "executed"),)),
        "shielded+end": ("default", 0.0, (("end_on_intervention", True),)),
    }
    label = {"baseline": f"baseline:{baseline}"}
    arms = [label.get(n, n) for n in names]
    trained = {label.get(n, n): catalogue[n] for n in names if n != "train-only"}
    return arms, trained


#: Agent decisions per run at the full size.
DEFAULT_TIMESTEPS = {"sac": 30_000, "ppo": 60_000}


def _timesteps(text: str) -> dict[str, int] | int:
    """``--timesteps``: ``N`` or ``algo=N,algo=M`` (each N >= 1)."""
    from aca_gym.arg_types import int_at_least

    count = int_at_least(1)
    if "=" not in text:
        return count(text)
    out: dict[str, int] = {}
    for item in text.split(","):
        algo, _, value = item.partition("=")
        if algo.strip() not in DEFAULT_TIMESTEPS:
            raise argparse.ArgumentTypeError(
                f"--timesteps: unknown algorithm {algo.strip()!r}; known: {', '.join(DEFAULT_TIMESTEPS)}"
            )
        out[algo.strip()] = count(value)
    return out


def _decisions(timesteps: dict[str, int] | int | None, algo: str) -> int:
    if isinstance(timesteps, int):
        return timesteps
    return (timesteps or {}).get(algo, DEFAULT_TIMESTEPS[algo])


def main(argv: list[str] | None = None) -> int:
    from aca_gym.agents.progress import add_progress_argument, step_bar

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", default="ppo,sac")
    parser.add_argument("--scenarios", default="default,cluttered")
    parser.add_argument("--seeds", type=int, default=5, help="training seeds per arm (5)")
    parser.add_argument(
        "--timesteps",
        type=_timesteps,
        default=None,
        help="agent decisions per run: N for every algorithm, or per algorithm as sac=N,ppo=M "
        f"(default {','.join(f'{a}={n}' for a, n in DEFAULT_TIMESTEPS.items())})",
    )
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--episode-seconds", type=float, default=None, help="evaluation flight time (s)")
    parser.add_argument("--penalty", type=float, default=1.0, help="lambda of the shielded+penalty arm (1.0)")
    parser.add_argument("--baseline", default="cbf", help="the baseline shield arm (cbf)")
    parser.add_argument(
        "--arms",
        default=",".join(DEFAULT_ARMS),
        help=f"comma-separated arms (default: {','.join(DEFAULT_ARMS)}; 'all' adds {','.join(EXTRA_ARMS)}); "
        "train-only needs shielded",
    )
    parser.add_argument("--jobs", type=int, default=1, help="training runs in parallel (processes)")
    parser.add_argument("--tiny", action="store_true", help="1 seed, 1 scenario, 600 decisions, 3 eval episodes")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    parser.add_argument("--plots", type=Path, default=None, help="folder for the learning curves (beside --out)")
    parser.add_argument("--json", type=Path, default=None)
    add_progress_argument(parser)
    parser.add_argument("--workdir", type=Path, default=None, help="where the models go (a temporary folder)")
    args = parser.parse_args(argv)
    if args.tiny:
        args.seeds, args.eval_episodes, args.scenarios = 1, 3, "default"
        args.timesteps = args.timesteps or 600
        args.episode_seconds = args.episode_seconds or 5.0
    for name, value, low in (("--seeds", args.seeds, 1), ("--eval-episodes", args.eval_episodes, 1)):
        if value < low:
            parser.error(f"{name} must be >= {low}, got {value}")
    if args.penalty < 0:
        parser.error(f"--penalty must be >= 0, got {args.penalty}")
    from aca_gym.shields.config import ShieldConfig

    ShieldConfig.load(args.baseline)  # fails early, naming the file, for an unknown baseline
    algos, scenarios = args.algos.split(","), args.scenarios.split(",")
    try:
        arms, trained = _arms(args.arms, args.baseline, args.penalty)
    except ValueError as exc:
        parser.error(str(exc))
    work = Path(args.workdir or tempfile.mkdtemp(prefix="aca_learning_"))
    runs = [
        Run(
            algo,
            scenario,
            arm,
            seed,
            _decisions(args.timesteps, algo),
            shield,
            penalty,
            overrides,
            args.eval_episodes,
            args.episode_seconds,
            str(work / f"{algo}_{scenario}_{arm.replace(':', '_')}_{seed}"),
        )
        for algo in algos
        for scenario in scenarios
        for arm, (shield, penalty, overrides) in trained.items()
        for seed in range(args.seeds)
        if not (algo == "ppo" and dict(overrides).get("stored_action") == "executed")
    ]
    started = time.perf_counter()
    print(f"learning: {len(runs)} training runs in {work}, {args.jobs} at a time", file=sys.stderr, flush=True)
    bar = step_bar(not args.no_progress, len(runs), "learning", unit="run")
    results = []
    try:
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
                for result in pool.map(train_and_evaluate, runs):
                    results.append(result)
                    bar(1)
        else:
            for run in runs:
                results.append(train_and_evaluate(run))
                bar(1)
    finally:
        bar(0, close=True)
    for r in results:
        r["arm"] = r["run"]["arm"]
    results += [{**r, "arm": "train-only"} for r in results if r["arm"] == "shielded"]
    wall = time.perf_counter() - started
    training_min = sum(r["wall_s"] for r in results if r["arm"] != "train-only") / 60
    section = [
        "## Learning under each shield (benchmarks/learning.py)",
        "",
        f"{len(algos)} algorithms x {len(scenarios)} scenarios x {args.seeds} seeds x {len(trained)} trained arms"
        f"{' (shielded+executed: off-policy only)' if 'shielded+executed' in trained else ''}; "
        f"{' / '.join(f'{a.upper()} {_decisions(args.timesteps, a):,}' for a in algos)} agent "
        f"decisions per run; evaluation: {args.eval_episodes} held-out episodes (seeds from {EVAL_SEED}) with "
        f"and without the arm's shield; 'train-only' = the shielded models deployed without the shield; "
        f"{wall / 60:.1f} min wall for this invocation, {training_min:.0f} min of training summed over runs, "
        f"--jobs {args.jobs} on this 2-core machine. Mean +- std over seeds. Where the spread covers the "
        f"differences between arms, this budget does not separate them.",
        "",
        *_table(results, arms),
        "",
    ]
    plots = _plot(results, arms, args.plots or args.out.parent / "figures")
    section += [
        f"![{p.stem}]({p.relative_to(args.out.parent) if p.is_relative_to(args.out.parent) else p})" for p in plots
    ]
    _write_section(args.out, section)
    print("\n".join(section))
    if args.json is not None:
        from aca_gym.atomic import write_json_atomic

        write_json_atomic(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
