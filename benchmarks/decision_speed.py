"""Speed of the shield's decision, old code against new code side by side, and the recorded decision states.

    python benchmarks/decision_speed.py --record              # (re)write tests/shields/data/decisions.npz
    python benchmarks/decision_speed.py --old /tmp/old        # replay + env steps, old and new alternated
    python benchmarks/decision_speed.py --old /tmp/old --ppo  # + PPO fps, shielded and unshielded

``--old DIR`` is a checkout of the project (``git worktree add DIR <commit>``) whose ``shields/`` is imported
in place of this tree's, in a subprocess, with its own shield configs and prediction models (``configs/shields``,
``configs/models``: a field added since would not load in the old code); the rest of the package and of
``configs/`` is this tree's.  Each measurement runs in
its own subprocess, old and new alternated ``--rounds`` times, so that a change of the shared machine's load
hits both; reported are medians over the rounds, and rates per CPU second (``time.process_time``) beside the
wall-clock ones.

Measurements:

* **replay**: every decision of ``tests/shields/data/decisions.npz`` (seeded shielded episodes of reckless
  operators) re-decided in order, each timed 3 times (the median of the 3 counts); median and 95th
  percentile per kind of the *recorded* decision (pass-through, intervention, fallback);
* **env**: steps/s of ``ACARoom-v0`` (``default``) under seeded random full-stick commands (every axis at
  -1 or +1, held 0.2-1.6 s), unshielded and shielded alternately on the same commands;
* **ppo** (``--ppo``): ``aca-gym train --algo ppo --timesteps 6144 --no-progress`` with and without
  ``--no-shield``, alternated; the fps the command prints.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "shields" / "data" / "decisions.npz"

#: Recorded episodes: (scenario, operator, seed, shield config, vehicle, seconds).
EPISODES = [
    ("paper_boundary", "reckless-wall", 0, "default", "ardrone2", 5.0),
    ("paper_boundary", "reckless-corner", 1, "default", "ardrone2", 5.0),
    ("paper_boundary", "reckless-random", 2, "default", "ardrone2", 5.0),
    ("paper_wall_protrusion", "reckless-oblique", 3, "default", "ardrone2", 5.0),
    ("paper_edge", "reckless-obstacle", 4, "default", "ardrone2", 5.0),
    ("cluttered", "reckless-beeline", 5, "default", "ardrone2", 5.0),
    ("default", "reckless-random", 6, "default", "ardrone2", 5.0),
    ("paper_floor_protrusion", "reckless-floor", 7, "default", "ardrone2", 5.0),
    ("default", "reckless-climb-diagonal", 8, "default", "ardrone2", 5.0),
    ("cluttered", "reckless-random", 9, "default", "crazyflie", 4.0),
    ("paper_boundary", "reckless-corner", 10, "paper", "ardrone2", 3.0),
    ("paper_edge", "reckless-random", 11, "paper", "ardrone2", 3.0),
]


# ---------------------------------------------------------------------------------------------------- record
def record(out: Path = DATA) -> dict[str, int]:
    """Fly :data:`EPISODES` under the shield and store every decision's input and output (atomically)."""
    import gymnasium

    import aca_gym  # noqa: F401
    from aca_gym.agents.operators import make_operator
    from aca_gym.atomic import atomic_path
    from aca_gym.shields import ACAShield

    arrays: dict[str, list[np.ndarray]] = {k: [] for k in ("state", "command", "applied", "flags", "ttc")}
    episode_of: list[int] = []
    meta = []
    for e, (scenario, operator, seed, config, vehicle, seconds) in enumerate(EPISODES):
        env = ACAShield(
            gymnasium.make("ACARoom-v0", scenario=scenario, vehicle=vehicle, max_episode_steps=10**6), config=config
        )
        obs, _ = env.reset(seed=seed)
        f = env.filter
        base = env.unwrapped
        op = make_operator(operator, base.room, base.command_limits, seed=seed)
        op.reset(room=base.room, seed=seed)
        meta.append(
            {
                "scenario": scenario,
                "operator": operator,
                "seed": seed,
                "config": config,
                "vehicle": vehicle,
                "limits": f.limits.tolist(),
                "radius": f.robot_radius,
            }
        )
        arrays.setdefault(f"facets{e}", []).append(f.facets.triangles)
        arrays.setdefault(f"surface{e}", []).append(f.facets.surface)
        if f.tolerance_facets is not None:
            arrays.setdefault(f"tolerance{e}", []).append(f.tolerance_facets.triangles)
        decide = f.decide

        def logged(state, command, _decide=decide, _e=e):
            d = _decide(state, command)
            arrays["state"].append(np.array(state, dtype=np.float64))
            arrays["command"].append(np.array(command, dtype=np.float64))
            arrays["applied"].append(np.array(d.command, dtype=np.float64))
            arrays["flags"].append(np.array([d.intervened, d.fallback, d.constraints, d.active_constraints]))
            arrays["ttc"].append(np.array([d.time_to_collision]))
            episode_of.append(_e)
            return d

        f.decide = logged
        for _ in range(int(round(seconds / 0.02))):
            action, _ = op.predict(obs)
            obs, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break
        env.close()
    data = {
        k: (np.stack(v) if k in ("state", "command", "applied", "flags", "ttc") else v[0]) for k, v in arrays.items()
    }
    data["episode"] = np.array(episode_of, dtype=np.int64)
    data["meta"] = np.array(json.dumps(meta))
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **data)
    flags = data["flags"]
    return {
        "decisions": len(flags),
        "interventions": int(flags[:, 0].sum()),
        "fallbacks": int(flags[:, 1].sum()),
    }


def load_filters(data: dict, recorded_fallback: bool = False, **options) -> list:
    """One fresh :class:`ACAFilter` per recorded episode, configured and with the facets as recorded
    (``options``: more keyword arguments of the filter, e.g. ``sensitivities="central"``).

    ``recorded_fallback``: the fallback of the recording's code (no tilt-square corners, no sideways turns:
    docs/shield.md, Failure classes (f); a climb or descent beside a horizontal brake predicted held for all
    of tau, the brake released to level: (i), (h)) instead of today's."""
    from aca_gym.room import ROOM_FACETS
    from aca_gym.shields.config import bundled_model, load_shield_config
    from aca_gym.shields.fallback import EARLIER_FALLBACK
    from aca_gym.shields.filter import ACAFilter

    filters = []
    for e, m in enumerate(json.loads(str(data["meta"]))):
        config = load_shield_config(m["config"])
        f = ACAFilter(
            bundled_model(m["vehicle"], config.model_structure),
            config,
            np.array(m["limits"]),
            m["radius"],
            config.R,
            **options,
        )
        # Every recorded episode flew the env's room: its first ROOM_FACETS facets.
        f.set_facets(data[f"facets{e}"], data[f"surface{e}"], data.get(f"tolerance{e}"), ROOM_FACETS)
        if recorded_fallback:
            for name, value in EARLIER_FALLBACK.items():
                setattr(f, name, value)
        filters.append(f)
    return filters


def replay_decisions(
    data: dict, repeats: int = 1, times: np.ndarray | None = None, recorded_fallback: bool = False, **options
) -> dict[str, np.ndarray]:
    """Re-decide every recorded decision in order; the outputs (like the recorded arrays) and, if ``times``
    is given, each decision's median time over ``repeats`` calls (ns) written into it (``recorded_fallback``:
    see :func:`load_filters`)."""
    filters = load_filters(data, recorded_fallback, **options)
    n = len(data["episode"])
    applied = np.empty((n, 3))
    flags = np.empty((n, 4), dtype=np.int64)
    ttc = np.empty((n, 1))
    reps = np.empty(repeats)
    for i in range(n):
        f = filters[int(data["episode"][i])]
        x, u = data["state"][i], data["command"][i]
        for r in range(repeats):
            t0 = time.perf_counter_ns()
            d = f.decide(x, u)
            reps[r] = time.perf_counter_ns() - t0
        if times is not None:
            times[i] = np.median(reps)
        applied[i] = d.command
        flags[i] = (d.intervened, d.fallback, d.constraints, d.active_constraints)
        ttc[i] = d.time_to_collision
    return {"applied": applied, "flags": flags, "ttc": ttc}


def load(path: Path = DATA) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


# ---------------------------------------------------------------------------------------------------- workers
def _worker_replay() -> dict:
    data = load()
    replay_decisions(data)  # warm-up: compile or load the kernels, touch every code path
    times = np.empty(len(data["episode"]))
    cpu0 = time.process_time()
    wall0 = time.perf_counter()
    out = replay_decisions(data, repeats=3, times=times)
    cpu = time.process_time() - cpu0
    wall = time.perf_counter() - wall0
    flags = data["flags"]
    kinds = {
        "pass-through": flags[:, 0] == 0,
        "intervention": (flags[:, 0] == 1) & (flags[:, 1] == 0),
        "fallback": flags[:, 1] == 1,
    }
    res = {"cpu_s": cpu, "wall_s": wall, "decisions": int(len(times)) * 3}
    for name, mask in kinds.items():
        t = times[mask] / 1e3
        res[name] = [int(mask.sum()), float(np.median(t)), float(np.percentile(t, 95))]
    res["applied_max_diff"] = float(np.max(np.abs(out["applied"] - data["applied"])))
    res["flags_differ"] = int(np.sum(np.any(out["flags"] != data["flags"], axis=1)))
    return res


def full_stick_actions(steps: int, seed: int = 0) -> np.ndarray:
    """Normalised commands (steps, 3): every axis at -1 or +1, a new draw held for 0.2-1.6 s."""
    rng = np.random.default_rng(seed)
    out = np.empty((steps, 3), dtype=np.float32)
    i = 0
    while i < steps:
        hold = max(1, int(round(rng.uniform(0.2, 1.6) / 0.02)))
        out[i : i + hold] = rng.choice([-1.0, 1.0], size=3)
        i += hold
    return out


def _worker_env(steps: int = 2000, repeats: int = 3) -> dict:
    import gymnasium

    import aca_gym  # noqa: F401
    from aca_gym.shields import ACAShield

    actions = full_stick_actions(steps)
    envs = []
    for shielded in (False, True):
        env = gymnasium.make("ACARoom-v0", scenario="default", max_episode_steps=10**6)
        env = ACAShield(env) if shielded else env
        env.reset(seed=0)
        for a in actions[:100]:  # warm-up
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        envs.append(env)
    wall: list[list[float]] = [[], []]
    cpu: list[list[float]] = [[], []]
    for _ in range(repeats):
        for i, env in enumerate(envs):
            env.reset(seed=1)
            c0, t0 = time.process_time(), time.perf_counter()
            for a in actions:
                _, _, term, trunc, _ = env.step(a)
                if term or trunc:
                    env.reset()
            wall[i].append(steps / (time.perf_counter() - t0))
            cpu[i].append(steps / (time.process_time() - c0))
    for env in envs:
        env.close()
    return {
        "unshielded": float(np.median(wall[0])),
        "shielded": float(np.median(wall[1])),
        "unshielded_cpu": float(np.median(cpu[0])),
        "shielded_cpu": float(np.median(cpu[1])),
    }


#: The folders of ``configs/`` that the old code reads from its own checkout (:func:`old_configs`): its shield
#: configs and prediction models, whose fields are those its ``shields/`` knows.
OLD_CONFIG_FOLDERS = ("shields", "models")


def old_configs(old: Path, into: Path) -> Path:
    """A ``configs/`` directory for the old code of the checkout ``old``: this tree's, with the folders
    :data:`OLD_CONFIG_FOLDERS` taken from the checkout (a config field added since would make the old
    ``shields/`` reject this tree's YAML files); the scenarios and vehicles stay this tree's, so that both
    sides fly the same workload.  Written under ``into``; returns its path."""
    merged = into / "configs"
    shutil.copytree(ROOT / "configs", merged)
    for folder in OLD_CONFIG_FOLDERS:
        if (old / "configs" / folder).is_dir():
            shutil.rmtree(merged / folder)
            shutil.copytree(old / "configs" / folder, merged / folder)
    return merged


def _bootstrap(shields: Path | None, configs: Path | None = None) -> None:
    """Import ``aca_gym.shields`` from ``shields`` (a directory) instead of this tree's, and the bundled configs
    from ``configs`` (see :func:`old_configs`)."""
    if shields is None:
        return
    import __editable___aca_gym_0_1_0_finder as finder  # the editable install's import map

    finder.MAPPING["aca_gym.shields"] = str(shields)
    if configs is not None:
        finder.MAPPING["aca_gym.configs"] = str(configs)


def _run(kind: str, shields: Path | None, extra: list[str] | None = None, configs: Path | None = None) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg", NUMBA_CACHE_DIR=str(ROOT / ".numba_cache"))
    if kind == "ppo":
        with tempfile.TemporaryDirectory() as tmp:
            argv = ["train", "--algo", "ppo", "--timesteps", "6144", "--no-progress", "--out", tmp] + (extra or [])
            code = (
                f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import decision_speed as d; "
                f"d._bootstrap({None if shields is None else str(shields)!r}, "
                f"{None if configs is None else str(configs)!r}); from aca_gym.cli import main; "
                f"sys.exit(main({argv!r}))"
            )
            c0 = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
            fps = float(re.search(r"^fps\s+([0-9.]+)", out.stdout, re.M).group(1))
            return {"fps": fps, "process_wall_s": time.perf_counter() - c0}
    cmd = [sys.executable, __file__, "--worker", kind] + (["--shields", str(shields)] if shields else [])
    cmd += ["--configs", str(configs)] if shields and configs else []
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def compare(old: Path, rounds: int, ppo: bool) -> dict:
    """Old (``old/shields``) and new (this tree) alternated ``rounds`` times per measurement."""
    results: dict[str, dict[str, list]] = {"replay": {"old": [], "new": []}, "env": {"old": [], "new": []}}
    with tempfile.TemporaryDirectory() as tmp:
        configs = old_configs(old, Path(tmp))
        for _ in range(rounds):
            for kind in ("replay", "env"):
                for label, shields in (("old", old / "shields"), ("new", None)):
                    results[kind][label].append(_run(kind, shields, configs=configs))
        if ppo:
            results["ppo"] = {k: [] for k in ("old shielded", "new shielded", "unshielded")}
            for _ in range(rounds):
                results["ppo"]["unshielded"].append(_run("ppo", None, ["--no-shield"]))
                results["ppo"]["old shielded"].append(_run("ppo", old / "shields", configs=configs))
                results["ppo"]["new shielded"].append(_run("ppo", None))
    return results


def _med(values) -> float:
    return float(np.median(values))


def report(results: dict) -> str:
    lines = ["| measurement | old | new | new / old |", "|---|---|---|---|"]
    rep = results["replay"]
    for kind in ("intervention", "pass-through", "fallback"):
        for col, label in ((1, "median"), (2, "p95")):
            o = _med([r[kind][col] for r in rep["old"]])
            n = _med([r[kind][col] for r in rep["new"]])
            count = rep["new"][0][kind][0]
            lines.append(f"| {kind} decision {label} (us, {count} recorded) | {o:.1f} | {n:.1f} | {n / o:.2f} |")
    o = _med([r["decisions"] / r["cpu_s"] for r in rep["old"]])
    n = _med([r["decisions"] / r["cpu_s"] for r in rep["new"]])
    lines.append(f"| replayed decisions per CPU second | {o:.0f} | {n:.0f} | {n / o:.2f} |")
    env = results["env"]
    for key in ("", "_cpu"):
        ratios = {lab: _med([r["shielded" + key] / r["unshielded" + key] for r in env[lab]]) for lab in ("old", "new")}
        what = "per CPU second" if key else "wall"
        lines.append(
            f"| env steps shielded / unshielded, full stick, {what} | {ratios['old']:.2f} | {ratios['new']:.2f} | "
            f"{ratios['new'] / ratios['old']:.2f} |"
        )
    lines.append(
        f"| env steps/s shielded (wall) | {_med([r['shielded'] for r in env['old']]):.0f} | "
        f"{_med([r['shielded'] for r in env['new']]):.0f} | |"
    )
    lines.append(
        f"| env steps/s unshielded (wall) | {_med([r['unshielded'] for r in env['old']]):.0f} | "
        f"{_med([r['unshielded'] for r in env['new']]):.0f} | |"
    )
    if "ppo" in results:
        ppo = results["ppo"]
        plain = _med([r["fps"] for r in ppo["unshielded"]])
        o = _med([r["fps"] for r in ppo["old shielded"]])
        n = _med([r["fps"] for r in ppo["new shielded"]])
        lines.append(
            f"| PPO fps shielded / unshielded ({plain:.0f} fps unshielded) | {o / plain:.2f} | {n / plain:.2f} | |"
        )
        lines.append(
            "| PPO fps per run: unshielded / old / new | "
            + " / ".join(
                ",".join(f"{r['fps']:.0f}" for r in ppo[k]) for k in ("unshielded", "old shielded", "new shielded")
            )
            + " | | |"
        )
    diffs = [r["applied_max_diff"] for r in rep["new"]]
    lines.append(f"| new vs recorded: max abs diff of the applied command | | {max(diffs):.2e} | |")
    lines.append(
        f"| new vs recorded: decisions whose flags differ | | {max(r['flags_differ'] for r in rep['new'])} | |"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help=f"write {DATA.relative_to(ROOT)} with this tree's code")
    parser.add_argument("--old", type=Path, default=None, metavar="DIR", help="checkout of the old code")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--ppo", action="store_true")
    parser.add_argument("--json", type=Path, default=None, help="also write the raw results (JSON)")
    parser.add_argument("--worker", choices=("replay", "env"), help=argparse.SUPPRESS)
    parser.add_argument("--shields", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--configs", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        _bootstrap(args.shields, args.configs)
        print(json.dumps(_worker_replay() if args.worker == "replay" else _worker_env()))
        return
    if args.record:
        print(record())
        return
    if args.old is None:
        parser.error("give --old DIR (a checkout of the old code) or --record")
    results = compare(args.old, args.rounds, args.ppo)
    if args.json:
        from aca_gym.atomic import write_json_atomic

        write_json_atomic(args.json, results)
    print(report(results))


if __name__ == "__main__":
    main()
