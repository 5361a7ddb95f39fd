"""Generate docs/results.md: the headline tables of aca-gym, measured in one run on this machine.

1. Every reckless operator in every scenario, with and without the shield (same seeds), N episodes each:
   collision episodes, the 95% upper confidence bound on the per-episode collision probability, success,
   intervention rate, |du| and the minimum clearance.
2. Training with and without the shield (SAC on ``default`` by default): collision episodes during training, then the
   final success over evaluation episodes with the shield; and the committed pretrained agent with and
   without the shield.
3. The tau sweep of Fig. 4 (paper filter) and the five Section V-D experiments.

Usage (the full size; an hour or more on 2 cores)::

    python benchmarks/results.py --episodes 100 --train-timesteps 30000 --jobs 2

Small (a smoke run of every part)::

    python benchmarks/results.py --episodes 3 --episode-seconds 5 --train-timesteps 1500 --eval-episodes 5

Writes ``docs/results.md`` (atomically) unless ``--out`` says otherwise; ``--json`` also writes the raw rows.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

from aca_gym.agents.backends import add_backend_arguments, backend_from_args, map_episodes  # noqa: E402
from aca_gym.agents.experiments import EXPERIMENTS, run_experiment, tau_sweep  # noqa: E402
from aca_gym.agents.operators import operator_names  # noqa: E402
from aca_gym.agents.policies import pretrained_path  # noqa: E402
from aca_gym.agents.runs import evaluate_runs  # noqa: E402
from aca_gym.atomic import write_json_atomic, write_text_atomic  # noqa: E402
from aca_gym.config import available_configs  # noqa: E402
from aca_gym.constants import ALGOS  # noqa: E402


def _pair(job: tuple[str, str, int, int, float]) -> list[dict[str, Any]]:
    policy, scenario, episodes, seed, seconds = job
    runs, _ = evaluate_runs(
        policy, episodes=episodes, seed=seed, scenario=scenario, shields=(True, False), episode_seconds=seconds
    )
    return runs


def _battery(
    policies: list[str], scenarios: list[str], episodes: int, seed: int, seconds: float, backend: tuple
) -> list[dict[str, Any]]:
    """Each (policy, scenario) pair shielded and unshielded, one pair per task on ``backend``
    (``(backend, address, jobs)``)."""
    work = [(p, s, episodes, seed, seconds) for s in scenarios for p in policies]
    results = map_episodes(_pair, work, *backend)
    return [run for pair in results for run in pair]


def _fmt_rate(run: dict[str, Any]) -> str:
    return f"{run['collision_episodes']}/{run['episodes']} (ucb95 {run['collision_rate_ucb95']:.3f})"


def _battery_table(rows: list[dict[str, Any]]) -> list[str]:
    out = [
        "| policy | scenario | collisions, shield on | collisions, shield off | success on / off | "
        "intervention rate | mean / p95 / max |du| | min clearance on (m) | fallback steps |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for on, off in zip(rows[0::2], rows[1::2], strict=True):
        du = on["delta_u_norm"]
        out.append(
            f"| {on['policy']} | {on['scenario']} | {_fmt_rate(on)} | {_fmt_rate(off)} | "
            f"{on['success_rate']:.2f} / {off['success_rate']:.2f} | {on['intervention_rate']:.3f} | "
            f"{du['mean']:.3f} / {du['p95']:.3f} / {du['max']:.3f} | {on['min_clearance']:.3f} | "
            f"{on['fallbacks']} |"
        )
    total_on = sum(r["collision_episodes"] for r in rows[0::2])
    eps_on = sum(r["episodes"] for r in rows[0::2])
    total_off = sum(r["collision_episodes"] for r in rows[1::2])
    from aca_gym.metrics import binomial_upper_bound

    out.append("")
    out.append(
        f"All pairs: **{total_on} collision episodes in {eps_on} shielded episodes** (95% upper bound on the "
        f"per-episode collision probability {binomial_upper_bound(total_on, eps_on):.4f}); "
        f"{total_off} in {eps_on} unshielded episodes on the same seeds."
    )
    return out


def _training(algo: str, timesteps: int, eval_episodes: int, seed: int, workdir: Path) -> list[dict[str, Any]]:
    from aca_gym.agents.training import train

    rows = []
    for shield in (True, False):
        out = workdir / f"{algo}_{'shield' if shield else 'noshield'}"
        summary = train(
            algo=algo,
            timesteps=timesteps,
            out=out,
            shield=shield,
            scenario="default",
            seed=seed,
            command=f"aca-gym train --algo {algo} --timesteps {timesteps} --out {out.name}"
            f"{'' if shield else ' --no-shield'} --seed {seed}",
        )
        runs, _ = evaluate_runs(
            str(out / "model.zip"), episodes=eval_episodes, seed=10_000, scenario="default", shields=(True,)
        )
        rows.append({"shield": shield, "summary": summary, "eval": runs[0]})
    return rows


def _training_table(rows: list[dict[str, Any]]) -> list[str]:
    out = [
        "| trained | timesteps | episodes | collision episodes during training | intervention rate | wall (s) "
        "| fps | final success (evaluated with the shield) | eval collisions |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s, e = r["summary"], r["eval"]
        out.append(
            f"| {'with' if r['shield'] else 'without'} shield | {s['timesteps']} | {s['episodes']} | "
            f"{s['collision_episodes_during_training']} | {s['intervention_rate']:.3f} | {s['wall_s']:.0f} | "
            f"{s['fps']:.0f} | {e['success_rate']:.2f} ({e['episodes']} episodes) | {_fmt_rate(e)} |"
        )
    return out


def _eval_table(runs: list[dict[str, Any]]) -> list[str]:
    out = [
        "| policy | scenario | shield | episodes | success | collisions | intervention rate | mean return |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        out.append(
            f"| {r['policy']} | {r['scenario']} | {'on' if r['shield'] else 'off'} | {r['episodes']} | "
            f"{r['success_rate']:.2f} | {_fmt_rate(r)} | {r['intervention_rate']:.3f} | {r['mean_return']:.2f} |"
        )
    return out


def _section(heading: str, intro: str, table: list[str], seconds: float) -> list[str]:
    """A timed section of the report: heading, one line of context, its table, and its wall time (s)."""
    return [heading, "", intro, ""] + table + ["", f"({seconds:.0f} s)", ""]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100, help="episodes per policy, scenario and shield setting")
    parser.add_argument("--episode-seconds", type=float, default=20.0, help="flight time per episode (s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--policies", nargs="+", default=operator_names(reckless_only=True))
    parser.add_argument("--scenarios", nargs="+", default=available_configs("scenarios"))
    parser.add_argument("--train-algo", choices=ALGOS, default="sac")
    parser.add_argument(
        "--train-timesteps",
        type=int,
        default=30_000,
        help="agent decisions per training run (0 skips the training table)",
    )
    parser.add_argument("--eval-episodes", type=int, default=100, help="evaluation episodes of trained agents")
    add_backend_arguments(parser, jobs_help="workers of the battery (> 1 without --backend: processes)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.eval_episodes < 1 or args.train_timesteps < 0:
        parser.error("--episodes, --eval-episodes must be >= 1 and --train-timesteps >= 0")
    try:
        backend = backend_from_args(args)
    except ValueError as exc:
        parser.error(str(exc))

    start = time.perf_counter()
    started = dt.datetime.now(dt.timezone.utc)
    raw: dict[str, Any] = {}
    lines = [
        "# aca-gym results",
        "",
        f"Generated by `python benchmarks/results.py {' '.join(argv if argv is not None else sys.argv[1:])}` "
        f"on {started:%Y-%m-%d %H:%M} UTC.",
        "",
        f"Machine: {platform.platform()}, {os.cpu_count()} logical CPUs ({platform.processor() or 'unknown CPU'}), "
        f"Python {platform.python_version()}. Timings are wall-clock on a machine that may be shared.",
        "",
    ]

    t0 = time.perf_counter()
    battery = _battery(args.policies, args.scenarios, args.episodes, args.seed, args.episode_seconds, backend)
    raw["battery"] = battery
    lines += _section(
        f"## 1. Reckless operators in every scenario ({args.episodes} episodes of "
        f"{args.episode_seconds:g} s per cell and shield setting, seeds {args.seed}.."
        f"{args.seed + args.episodes - 1})",
        "Default shield (`configs/shields/default.yaml`). |du| in physical units over all shielded steps.",
        _battery_table(battery),
        time.perf_counter() - t0,
    )

    if args.train_timesteps > 0:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="aca_results_") as tmp:
            training = _training(args.train_algo, args.train_timesteps, args.eval_episodes, args.seed, Path(tmp))
        raw["training"] = training
        lines += _section(
            f"## 2. Training with and without the shield ({args.train_algo.upper()}, `default`, "
            f"{args.train_timesteps} decisions, configs/train/{args.train_algo}.yaml)",
            'Collisions during training are counted from the underlying env\'s `info["collision"]`.',
            _training_table(training),
            time.perf_counter() - t0,
        )
    if pretrained_path().is_file():
        runs, _ = evaluate_runs(
            "pretrained", episodes=args.eval_episodes, seed=10_000, scenario="default", shields=(True, False)
        )
        raw["pretrained"] = runs
        lines += ["### The committed pretrained agent (agents/pretrained/)", ""] + _eval_table(runs) + [""]

    sweep = tau_sweep()
    raw["tau_sweep"] = sweep
    lines += [
        "## 3. Tau sweep (Fig. 4): head-on at a virtual wall, the paper's filter",
        "",
        f"Start at rest {sweep['distance']:g} m before the wall, full pitch command. Positions in m along the "
        "wall normal from the start; `contact` is where the sphere touches the wall.",
        "",
        "| tau (s) | peak | past the wall | overshoot of rest | reversals | settling (s) | final standoff | response |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in sweep["results"]:
        lines.append(
            f"| {r['tau']:g} | {r['peak']:.3f} | {r['overshoot_past_wall']:.3f} | {r['overshoot']:.3f} | "
            f"{r['oscillations']} | {r['settling_time']:.2f} | {r['final_standoff']:.3f} | {r['response']} |"
        )
    lines += ["", f"Critically damped tau: **{sweep['critically_damped_tau']} s**.", ""]

    lines += [
        "## 4. Section V-D experiments (default shield)",
        "",
        "| experiment | shield | collision | min clearance (m) | intervention rate | mean |du| | measured |",
        "|---|---|---|---|---|---|---|",
    ]
    raw["experiments"] = []
    for name in EXPERIMENTS:
        res = run_experiment(name)
        raw["experiments"].append(res)
        for run in res["runs"]:
            own = {
                k: v
                for k, v in run.items()
                if k
                not in (
                    "shield",
                    "steps",
                    "collision",
                    "collision_time",
                    "min_clearance",
                    "intervention_rate",
                    "fallbacks",
                    "delta_u_norm",
                )
            }
            own_txt = ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in own.items())
            lines.append(
                f"| {name} | {'on' if run['shield'] else 'off'} | {'yes' if run['collision'] else 'no'} | "
                f"{run['min_clearance']:.3f} | {run['intervention_rate']:.3f} | "
                f"{run['delta_u_norm']['mean']:.3f} | {own_txt} |"
            )
    lines += ["", f"Total wall time: {time.perf_counter() - start:.0f} s.", ""]
    write_text_atomic(args.out, "\n".join(lines))
    if args.json is not None:
        write_json_atomic(args.json, raw)
    print(f"wrote {args.out} ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
