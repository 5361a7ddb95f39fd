"""The ``aca-gym`` command line: argparse and calls into :mod:`aca_gym.agents` (imported lazily).

Subcommands::

    aca-gym policies                       list the policies --policy accepts
    aca-gym rollout   --policy hover ...   per-episode lines: steps, collision, min clearance, return
    aca-gym evaluate  --policy NAME ...    the collisions / du table, --json/--csv/--plot/--video
    aca-gym train     --algo ppo ...       SB3 training under the shield
    aca-gym sweep     --algo ppo --seeds 0,1,2 ...   one training run per seed, side by side
    aca-gym identify  --vehicle ...        system identification of the shield's model
    aca-gym tau-sweep                      Fig. 4: head-on into a virtual wall for several tau
    aca-gym experiment NAME                Section V-D experiments
    aca-gym attack    --method cma ...     search for a collision, shield on and off (docs/attack.md)
    aca-gym replay    OUT.json             replay an attack's worst rollout or a recorded flight bit for bit
    aca-gym compare   --shields a,b,...    shields head to head on the same seeds (docs/compare.md)
    aca-gym fly       --scenario NAME      fly it yourself in the PyBullet GUI, behind the shield (docs/fly.md)

Bad input exits with status 2 and one line on stderr (``aca-gym CMD: error: ...``), no traceback
(set ``ACA_GYM_DEBUG=1`` to see it).
A stdout closed by its reader (``aca-gym policies | head -1``) ends the command quietly, status 141.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from aca_gym.agents.backends import add_backend_arguments
from aca_gym.arg_types import int_at_least as _int_at_least
from aca_gym.arg_types import non_negative_float as _non_negative_float
from aca_gym.arg_types import positive_float as _positive_float
from aca_gym.constants import ALGOS, EXPERIMENT_NAMES, TAU_SWEEP_TAUS

__all__ = ["main", "build_parser", "check_outputs"]

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
#: stdout was closed by its reader (128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141


class CommandError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(EXIT_BAD_INPUT)


#: How :func:`check_outputs` checks a bare path, by flag name (any other flag: a file).
_FLAG_KINDS = {"out": "folder", "plot": "plot", "video": "video"}
_OUTPUT_KINDS = ("file", "folder", "plot", "video", "json")


def check_outputs(**flags: str | Path | tuple[str, str | Path | None] | None) -> None:
    """Check every output path of a command before any work starts; one shared check for every command.

    Parameters
    ----------
    **flags
        Flag name (``_`` for ``-``, e.g. ``json=args.json``) to a path, ``None`` (not given), or a pair
        ``(kind, path)``.  ``kind`` is ``"file"`` (a writable folder, not a folder itself), ``"json"`` (a
        file ending in ``.json``), ``"folder"``, ``"plot"`` (a figure file) or ``"video"`` (mp4/gif); a bare
        path is a ``folder`` for ``out``, a ``plot`` for ``plot``, a ``video`` for ``video``, else a file.

    Raises
    ------
    ValueError
        ``--FLAG: ...`` naming the path as given and what is in the way.
    """
    from aca_gym.atomic import check_output_path

    for flag, value in flags.items():
        kind, path = value if isinstance(value, tuple) else (_FLAG_KINDS.get(flag, "file"), value)
        if path is None:
            continue
        if kind not in _OUTPUT_KINDS:
            raise ValueError(f"check_outputs: kind must be one of {', '.join(_OUTPUT_KINDS)}, got {kind!r}")
        name = "--" + flag.replace("_", "-")
        try:
            if kind == "plot":
                from aca_gym.agents.plots import check_plot_path

                check_plot_path(path)
            elif kind == "video":
                from aca_gym.agents.runs import check_video_path

                check_video_path(path)
            else:
                if kind == "json" and Path(path).suffix.lower() != ".json":
                    raise ValueError(f"{path}: the file must end in .json")
                check_output_path(path, folder=kind == "folder")
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None


def _shield_config_name(text: str) -> str:
    """argparse type of ``--shield``: a bundled shield config name (configs/shields/) or a YAML path that exists."""
    from aca_gym.config import config_file

    try:
        config_file("shields", text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


class _ShieldFlag(argparse.Action):
    """Store a shield config under one destination for ``--shield`` and its older spellings (``--config``,
    ``--shield-config``); two different spellings naming different shields is an error naming both."""

    def __call__(self, parser, namespace, values, option_string=None):  # type: ignore[override]
        seen = getattr(namespace, "_shield_flags", None) or {}
        for flag, value in seen.items():
            if flag != option_string and value != values:
                parser.error(f"{flag} {value} and {option_string} {values} name different shields; give one")
        seen[option_string] = values
        namespace._shield_flags = seen
        setattr(namespace, self.dest, values)


def _add_shield_argument(p: argparse.ArgumentParser, *aliases: str, optional_value: bool = False) -> None:
    """``--shield NAME|YAML`` (and ``aliases``, the older spellings) into ``args.shield``.

    ``optional_value``: a bare ``--shield`` means ``default`` and no flag means unshielded (``rollout``);
    otherwise no flag means the default shield and ``--no-shield`` turns it off.
    """
    from aca_gym.config import available_configs

    names = ", ".join(available_configs("shields"))
    if optional_value:
        text = (
            f"fly behind this shield config ({names} or a YAML path; a bare --shield: default); unshielded without it"
        )
    else:
        text = f"shield config: {names} or a YAML path (default: default)"
    if aliases:
        text += f"; {' and '.join(aliases)} {'are' if len(aliases) > 1 else 'is'} the same option"
    p.add_argument(
        "--shield",
        *aliases,
        dest="shield",
        action=_ShieldFlag,
        type=_shield_config_name,
        default=None,
        metavar="NAME|YAML",
        help=text,
        **({"nargs": "?", "const": "default"} if optional_value else {}),
    )


def _shield_off_and_named(args: argparse.Namespace) -> None:
    """``--no-shield`` with ``--shield NAME`` (or its older spelling) is a contradiction."""
    if args.no_shield and args.shield is not None:
        flag = next(iter(getattr(args, "_shield_flags", {"--shield": None})))
        raise CommandError(f"{flag} {args.shield} names a shield and --no-shield turns it off; give one")


# ---------------------------------------------------------------------------------------------- handlers
def _cmd_policies(args: argparse.Namespace) -> int:
    from aca_gym.agents.policies import format_policy_catalog

    print(format_policy_catalog())
    return 0


def _backend(args: argparse.Namespace) -> dict[str, object]:
    """The ``backend``, ``address`` and ``jobs`` keyword arguments from ``--backend/--address/--jobs``."""
    from aca_gym.agents.backends import backend_from_args

    backend, address, jobs = backend_from_args(args)
    return {"backend": backend, "address": address, "jobs": jobs}


def _cmd_rollout(args: argparse.Namespace) -> int:
    from aca_gym.agents.runs import evaluate_runs, format_episode_line

    check_outputs(plot=args.plot)
    _, records = evaluate_runs(
        args.policy,
        episodes=args.episodes,
        seed=args.seed,
        scenario=args.scenario,
        shields=(args.shield is not None,),
        shield_config=args.shield,
        episode_seconds=args.episode_seconds,
        algo=args.algo,
        on_episode=lambda rec, i: print(format_episode_line(rec, i), flush=True),
        perception=args.perception,
        sensor=args.sensor,
        **_backend(args),
    )
    if args.plot:
        from aca_gym.agents.plots import plot_episodes

        label = f"shield {args.shield}" if args.shield is not None else "shield off"
        plot_episodes([(label, records[0])], args.plot, title=f"{args.policy} on {args.scenario}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from aca_gym.agents.runs import RunsInterrupted, evaluate_runs

    check_outputs(json=args.json, csv=args.csv, plot=args.plot, video=args.video)
    if args.compare and args.no_shield:
        raise CommandError("--compare runs with and without the shield; do not combine it with --no-shield")
    _shield_off_and_named(args)
    shields = (True, False) if args.compare else (not args.no_shield,)
    backend = _backend(args)
    interrupted = False
    try:
        runs, records = evaluate_runs(
            args.policy,
            episodes=args.episodes,
            seed=args.seed,
            scenario=args.scenario,
            shields=shields,
            tau=args.tau,
            shield_config=args.shield,
            algo=args.algo,
            episode_seconds=args.episode_seconds,
            video=args.video,
            progress=not args.no_progress,
            perception=args.perception,
            sensor=args.sensor,
            **backend,
        )
    except RunsInterrupted as exc:
        runs, records, interrupted = exc.runs, exc.records, True
    _report_runs(args, runs, records, interrupted)
    if interrupted:
        finished = sum(len(r) for r in records)
        sys.stderr.write(
            f"aca-gym evaluate: interrupted; {finished} finished episodes kept"
            f"{' and written' if args.json or args.csv else ''}\n"
        )
        return EXIT_INTERRUPTED
    return 0


def _report_runs(args: argparse.Namespace, runs: list, records: list, interrupted: bool) -> None:
    """The table on stdout, then the --json/--csv/--plot files (``interrupted`` recorded in the JSON; a run
    interrupted before any episode finished still writes its JSON, with no runs)."""
    from aca_gym.agents.evaluation import format_table, shield_label
    from aca_gym.agents.runs import write_runs_csv, write_runs_json

    if not runs and not interrupted:
        return
    if runs:
        print(format_table(runs))
    if args.json:
        write_runs_json(args.json, runs, interrupted=interrupted)
    if args.csv:
        write_runs_csv(args.csv, runs)
    if args.plot and runs:
        from aca_gym.agents.plots import plot_episodes

        labelled = [(f"shield {shield_label(r)}", recs) for r, recs in zip(runs, records, strict=True)]
        plot_episodes(labelled, args.plot, title=f"{args.policy} on {args.scenario}")


def _cmd_train(args: argparse.Namespace) -> int:
    from aca_gym.agents.training import train

    check_outputs(out=args.out)
    if args.no_shield and args.intervention_penalty:
        raise CommandError("--intervention-penalty needs the shield (it penalises du); drop --no-shield")
    _shield_off_and_named(args)
    summary = train(
        algo=args.algo,
        timesteps=args.timesteps,
        out=args.out,
        shield=not args.no_shield,
        scenario=args.scenario,
        seed=args.seed,
        n_envs=args.n_envs,
        intervention_penalty=args.intervention_penalty,
        config=args.config,
        tau=args.tau,
        shield_config=args.shield,
        progress=not args.no_progress,
        command="aca-gym " + " ".join(shlex.quote(a) for a in args.argv),
    )
    for key in (
        "timesteps",
        "episodes",
        "collision_episodes_during_training",
        "intervention_rate",
        "success_rate_last_episodes",
        "wall_s",
        "fps",
        "interrupted",
    ):
        print(f"{key:36s} {summary[key]}")
    print(f"wrote {args.out}/model.zip and {args.out}/train_summary.json")
    if summary["interrupted"]:
        sys.stderr.write("aca-gym train: interrupted; the model so far is saved\n")
        return EXIT_INTERRUPTED
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from aca_gym.agents.sweep import AGGREGATED, parse_seeds, sweep

    check_outputs(out=args.out)
    _shield_off_and_named(args)
    seeds = parse_seeds(args.seeds)

    def on_seed(seed: int, summary: dict) -> None:
        print(
            f"seed {seed:4d}  timesteps {summary['timesteps']}  collision episodes "
            f"{summary['collision_episodes_during_training']}  success {summary['success_rate_last_episodes']:.2f}"
            f"  fps {summary['fps']:.0f}{'  (interrupted)' if summary['interrupted'] else ''}",
            flush=True,
        )

    result = sweep(
        algo=args.algo,
        seeds=seeds,
        timesteps=args.timesteps,
        out=args.out,
        shield=not args.no_shield,
        scenario=args.scenario,
        config=args.config,
        shield_config=args.shield,
        tau=args.tau,
        on_seed=on_seed,
        **_backend(args),
    )
    for key in AGGREGATED:
        if key in result["aggregate"]:
            agg = result["aggregate"][key]
            print(f"{key:36s} mean {agg['mean']:.3f}  std {agg['std']:.3f}")
    print(f"wrote {args.out}/sweep_summary.json and {args.out}/seed_<k>/")
    if result["interrupted"]:
        sys.stderr.write(f"aca-gym sweep: interrupted; {len(result['seeds'])} finished runs kept\n")
        return EXIT_INTERRUPTED
    return 0


def _cmd_tau_sweep(args: argparse.Namespace) -> int:
    from aca_gym.agents.experiments import format_tau_table, tau_sweep

    check_outputs(json=args.json, plot=args.plot)
    result = tau_sweep(
        taus=args.taus,
        speed=args.speed,
        distance=args.distance,
        seconds=args.seconds,
        shield_config=args.config,
        plot=args.plot,
        json_path=args.json,
    )
    print(format_tau_table(result))
    return 0


def _cmd_experiment(args: argparse.Namespace) -> int:
    from aca_gym.agents.experiments import format_experiment, run_experiment

    check_outputs(json=args.json, plot=args.plot)
    result = run_experiment(
        args.name,
        seed=args.seed,
        tau=args.tau,
        shield_config=args.config,
        seconds=args.seconds,
        plot=args.plot,
        json_path=args.json,
    )
    print(format_experiment(result))
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    """Build ``aca-gym identify``'s own parser from ``aca_gym.shields.identify`` now (not at --help time)."""
    try:
        from aca_gym.shields import identify as identify_module

        add_arguments, run = identify_module.add_arguments, identify_module.run
    except (ImportError, AttributeError) as exc:
        raise CommandError(f"aca_gym.shields.identify is not available yet ({exc})") from None
    parser = _Parser(prog="aca-gym identify", description=IDENTIFY_HELP)
    add_arguments(parser)
    parsed = parser.parse_args(args.rest)
    check_outputs(out=("file", parsed.out))
    return int(run(parsed))


def _cmd_attack(args: argparse.Namespace) -> int:
    from aca_gym.agents.attack_cli import run_attack

    return run_attack(args)


def _cmd_replay(args: argparse.Namespace) -> int:
    from aca_gym.agents.attack_cli import run_replay

    return run_replay(args)


def _cmd_compare(args: argparse.Namespace) -> int:
    from aca_gym.agents.compare import run_compare

    return run_compare(args)


def _cmd_fly(args: argparse.Namespace) -> int:
    from aca_gym.agents.fly_cli import run_fly

    check_outputs(record=("json", args.record))
    return run_fly(args)


_PLOT_HELP = (
    "trajectories over the room and du over time; with --perception sensed also PATH stem + _map_ep<k> per "
    "episode: the shield's voxel map (known free, unknown = shadow, occupied) at the path's median altitude"
)
IDENTIFY_HELP = "identify the shield's model coefficients from flight data (writes a model YAML)"


# ---------------------------------------------------------------------------------------------- parser
def _add_policy_args(p: argparse.ArgumentParser, episodes: int) -> None:
    p.add_argument(
        "--policy",
        required=True,
        metavar="NAME|PATH.zip",
        help="a scripted policy (aca-gym policies), 'pretrained' or an SB3 model zip",
    )
    p.add_argument(
        "--algo", choices=ALGOS, default=None, help="algorithm of a model zip (read from the file if omitted)"
    )
    p.add_argument("--episodes", type=_int_at_least(1), default=episodes, help=f"episodes (default {episodes})")
    p.add_argument("--seed", type=_int_at_least(0), default=0, help="episode i uses seed S + i (default 0)")
    p.add_argument("--scenario", default="default", help="bundled scenario name or YAML path (default: default)")
    p.add_argument(
        "--episode-seconds",
        type=_positive_float,
        default=None,
        metavar="S",
        help="flight time before truncation (default: the env's 30 s)",
    )
    p.add_argument(
        "--perception",
        choices=("oracle", "sensed"),
        default=None,
        help="the shield's obstacles: the env's true facets (oracle, the default) or its own voxel map from the "
        "on-board sensor (sensed; the env gets --sensor, lidar if none is named)",
    )
    p.add_argument(
        "--sensor", default=None, metavar="lidar|depth|YAML", help="the env's on-board sensor (default: none)"
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``aca-gym`` argument parser (every subcommand registered; nothing heavy imported)."""
    parser = _Parser(
        prog="aca-gym",
        description="ACA shield for tele-operated quadrotors: PyBullet env, "
        "shield, agents and the paper's experiments.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("policies", help="list the policies --policy accepts")
    p.set_defaults(func=_cmd_policies)

    p = sub.add_parser("rollout", help="fly episodes and print steps, collision, min clearance and return per episode")
    _add_policy_args(p, episodes=3)
    _add_shield_argument(p, optional_value=True)
    p.add_argument("--plot", default=None, metavar="PATH.png", help=_PLOT_HELP)
    add_backend_arguments(p)
    p.set_defaults(func=_cmd_rollout)

    p = sub.add_parser(
        "evaluate",
        help="evaluate a policy with/without the shield: collisions and du table",
        description="Columns: policy, scenario, shield, eps (episodes), coll (collision episodes), "
        "rate (collision rate), ucb95 (its one-sided 95%% Clopper-Pearson upper bound), succ "
        "(success rate), return (mean), interv (share of steps with du != 0), du_mean/du_p95/"
        "du_max (|du| over all steps, physical units), min_clr (minimum clearance, m), fallbk "
        "(fallback steps).",
    )
    _add_policy_args(p, episodes=20)
    p.add_argument("--no-shield", action="store_true", help="evaluate without the shield")
    p.add_argument("--compare", action="store_true", help="evaluate with and without the shield on the same seeds")
    p.add_argument("--tau", type=_positive_float, default=None, help="shield horizon (s), overrides the config")
    _add_shield_argument(p, "--config")
    p.add_argument(
        "--json", default=None, metavar="PATH", help='write {"runs": [...], "interrupted": bool} (atomically)'
    )
    p.add_argument("--csv", default=None, metavar="PATH", help="write one CSV row per run (atomically)")
    p.add_argument("--plot", default=None, metavar="PATH.png", help=_PLOT_HELP)
    p.add_argument("--video", default=None, metavar="PATH.mp4|gif", help="record the first episode (rgb_array)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_arguments(p)
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("train", help="train an SB3 agent (shielded by default)")
    p.add_argument("--algo", choices=ALGOS, required=True)
    p.add_argument("--timesteps", type=_int_at_least(1), required=True, help="env steps to train for")
    p.add_argument("--out", required=True, metavar="DIR", help="writes DIR/model.zip, DIR/train_summary.json, DIR/tb/")
    p.add_argument("--no-shield", action="store_true", help="train without the shield")
    p.add_argument("--scenario", default="default")
    p.add_argument("--seed", type=_int_at_least(0), default=0)
    p.add_argument("--n-envs", type=_int_at_least(1), default=1, help="> 1 uses SubprocVecEnv")
    p.add_argument(
        "--intervention-penalty",
        type=_non_negative_float,
        default=None,
        metavar="L",
        help="lambda: reward -= lambda du^T R du (default: the shield config's)",
    )
    p.add_argument("--tau", type=_positive_float, default=None, help="shield horizon (s)")
    _add_shield_argument(p, "--shield-config")
    p.add_argument("--config", default=None, metavar="YAML", help="hyper-parameters (default configs/train/ALGO.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser(
        "sweep",
        help="train one run per seed (out/seed_<k>/) on a backend; out/sweep_summary.json over the seeds",
    )
    p.add_argument("--algo", choices=ALGOS, required=True)
    p.add_argument("--seeds", required=True, metavar="0,1,2", help="seeds, comma separated or a range 0-4")
    p.add_argument("--timesteps", type=_int_at_least(1), required=True, help="env steps per run")
    p.add_argument("--out", required=True, metavar="DIR", help="writes DIR/seed_<k>/ and DIR/sweep_summary.json")
    p.add_argument("--no-shield", action="store_true", help="train without the shield")
    p.add_argument("--scenario", default="default")
    p.add_argument("--tau", type=_positive_float, default=None, help="shield horizon (s)")
    _add_shield_argument(p, "--shield-config")
    p.add_argument("--config", default=None, metavar="YAML", help="hyper-parameters (default configs/train/ALGO.yaml)")
    add_backend_arguments(p, jobs_help="runs at once (process: workers; ray: CPUs of the local Ray)")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("identify", help=IDENTIFY_HELP, add_help=False, prefix_chars="\0")
    p.add_argument("rest", nargs=argparse.REMAINDER, help="the arguments of aca-gym identify --help")
    p.set_defaults(func=_cmd_identify)

    p = sub.add_parser("tau-sweep", help="Fig. 4: fly head-on at a virtual wall for several tau")
    p.add_argument(
        "--taus",
        type=_positive_float,
        nargs="+",
        default=list(TAU_SWEEP_TAUS),
        help=f"horizons (s; default {' '.join(f'{t:g}' for t in TAU_SWEEP_TAUS)})",
    )
    p.add_argument(
        "--speed",
        type=_positive_float,
        default=None,
        help="operator command: full pitch unless given, as a fraction of tilt_max in (0, 1]",
    )
    p.add_argument(
        "--distance",
        type=_positive_float,
        default=8.0,
        help="start distance to the wall (m; long enough to reach top speed)",
    )
    p.add_argument("--seconds", type=_positive_float, default=10.0, help="flight time per tau (s)")
    p.add_argument(
        "--config",
        default="paper",
        metavar="YAML|NAME",
        help="shield config (default: the paper's filter, configs/shields/paper.yaml)",
    )
    p.add_argument("--plot", default=None, metavar="PATH.png")
    p.add_argument("--json", default=None, metavar="PATH")
    p.set_defaults(func=_cmd_tau_sweep)

    p = sub.add_parser("experiment", help="Section V-D experiments (operator vs shielded commands)")
    p.add_argument("name", choices=EXPERIMENT_NAMES)
    p.add_argument("--seed", type=_int_at_least(0), default=0)
    p.add_argument("--tau", type=_positive_float, default=None)
    p.add_argument("--config", default=None, metavar="YAML|NAME", help="shield config (default: default)")
    p.add_argument(
        "--seconds",
        type=_positive_float,
        default=None,
        help="flight time (s; default: the length of the experiment's operator script)",
    )
    p.add_argument("--plot", default=None, metavar="PATH.png")
    p.add_argument("--json", default=None, metavar="PATH")
    p.set_defaults(func=_cmd_experiment)
    from aca_gym.agents.attack_cli import ATTACK_HELP, REPLAY_HELP, add_attack_arguments, add_replay_arguments

    p = sub.add_parser("attack", help=ATTACK_HELP)
    add_attack_arguments(p)
    p.set_defaults(func=_cmd_attack)

    p = sub.add_parser("replay", help=REPLAY_HELP)
    add_replay_arguments(p)
    p.set_defaults(func=_cmd_replay)

    from aca_gym.agents.compare import COMPARE_HELP, add_compare_arguments

    p = sub.add_parser("compare", help=COMPARE_HELP)
    add_compare_arguments(p)
    p.set_defaults(func=_cmd_compare)

    from aca_gym.agents.fly_cli import FLY_HELP, add_fly_arguments

    p = sub.add_parser("fly", help=FLY_HELP)
    add_fly_arguments(p)
    p.set_defaults(func=_cmd_fly)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``aca-gym``; returns the exit status (0 ok, 2 bad input, 130 interrupted, 141 stdout closed).

    A reader that closes stdout early (``aca-gym policies | head -1``) ends the command quietly: no message,
    status 141 (128 + SIGPIPE, what a shell reports for a command killed by the closed pipe)."""
    try:
        status = _run(argv)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's flush at exit
        return status
    except BrokenPipeError:
        _discard_stdout()
        return EXIT_BROKEN_PIPE


def _discard_stdout() -> None:
    """Point stdout's file descriptor at the null device, so that the interpreter's final flush of what is
    still buffered does not raise (and print) a second BrokenPipeError."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real file descriptor (a captured stdout): nothing to flush
        pass


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    if args.version:
        from aca_gym import __version__

        print(__version__)
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        sys.stderr.write(f"aca-gym {args.command}: interrupted\n")
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        raise  # stdout closed by its reader: main ends quietly
    except (CommandError, ValueError, TypeError, OSError) as exc:
        if os.environ.get("ACA_GYM_DEBUG"):
            raise
        sys.stderr.write(f"aca-gym {args.command}: error: {_one_line(exc)}\n")
        return EXIT_BAD_INPUT
    except Exception as exc:
        if os.environ.get("ACA_GYM_DEBUG") or not _is_yaml_error(exc):
            raise
        sys.stderr.write(f"aca-gym {args.command}: error: {_one_line(exc)}\n")
        return EXIT_BAD_INPUT


def _is_yaml_error(exc: BaseException) -> bool:
    yaml = sys.modules.get("yaml")
    return yaml is not None and isinstance(exc, yaml.YAMLError)


def _one_line(exc: BaseException) -> str:
    """An exception as one line; a YAML error as ``malformed YAML in FILE, line N: problem``."""
    if _is_yaml_error(exc):
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        where = f" in {mark.name}, line {mark.line + 1}" if mark is not None else ""
        return " ".join(f"malformed YAML{where}: {problem}".split())
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
