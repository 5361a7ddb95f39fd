"""``aca-gym attack`` and ``aca-gym replay``: argparse wiring around :mod:`aca_gym.agents.adversary`.

Importing this module imports nothing heavy (argparse, json and typing only); the library is imported when
a command runs.  Bad input raises a one-line ``ValueError`` naming the flag (the CLI's ``main`` prints it).

    aca-gym attack --method cma|ppo|reactive [--scenario NAME | --room FILE.yaml] [--vehicle NAME]
                   [--shield CONFIG] [--disturbances JSON|FILE] [--budget N] [--seed K] [--jobs J]
                   [--backend serial|process|ray] [--address ADDR]
                   [--perception oracle|sensed] [--sensor lidar|depth|YAML]
                   [--json OUT.json] [--no-shield] [--segments S] [--segment-steps L] [--search-start]
                   [--restarts R] [--seconds T]
    aca-gym replay OUT.json [--no-shield] [--video FILE.mp4]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from aca_gym.agents.backends import add_backend_arguments
from aca_gym.arg_types import int_at_least as _int_at_least
from aca_gym.arg_types import positive_float as _positive_float
from aca_gym.metrics import format_fixed

__all__ = [
    "add_attack_arguments",
    "run_attack",
    "add_replay_arguments",
    "run_replay",
    "ATTACK_HELP",
    "REPLAY_HELP",
]

ATTACK_HELP = "search for a collision (CMA-ES, PPO adversary or reactive pilot), with and without the shield"
REPLAY_HELP = "replay an attack's worst rollout or a recorded flight (FLIGHT.json) bit for bit; print its clearance"
_METHODS = ("cma", "ppo", "reactive")


def add_attack_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``aca-gym attack`` on ``parser``."""
    parser.add_argument("--method", required=True, choices=_METHODS, help="the search (see docs/attack.md)")
    parser.add_argument("--scenario", default="default", help="bundled scenario name or YAML path (default: default)")
    parser.add_argument(
        "--room",
        default=None,
        metavar="FILE.yaml",
        help="a room YAML ({size, obstacles}, or a scenario YAML's room) replacing the scenario's",
    )
    parser.add_argument(
        "--vehicle", default=None, metavar="NAME", help="vehicle name or YAML (default: the scenario's)"
    )
    parser.add_argument(
        "--shield", default="default", metavar="CONFIG", help="shield config name or YAML path (default: default)"
    )
    parser.add_argument(
        "--disturbances",
        default=None,
        metavar="JSON|FILE",
        help="faults: a JSON object ('{\"latency_steps\": 1}') or a .json/.yaml file",
    )
    parser.add_argument(
        "--budget",
        type=_int_at_least(1),
        default=200,
        help="rollouts per search (cma, reactive) or env steps (ppo) (default 200)",
    )
    parser.add_argument("--seed", type=_int_at_least(0), default=0, help="seed of the search (default 0)")
    add_backend_arguments(
        parser,
        jobs_help="workers (default 1 with no --backend: this process; > 1: that many processes); "
        "the result does not depend on it",
    )
    parser.add_argument(
        "--perception",
        choices=("oracle", "sensed"),
        default=None,
        help="the shield's obstacles: the env's true facets (oracle, the default) or its own voxel map from the "
        "on-board sensor (sensed; the env gets --sensor, lidar if none is named)",
    )
    parser.add_argument(
        "--sensor",
        default=None,
        metavar="lidar|depth|YAML",
        help="the env's on-board sensor, shielded and unshielded runs alike (default: none; lidar when sensed)",
    )
    parser.add_argument("--json", default=None, metavar="OUT.json", help="write the result (atomically)")
    parser.add_argument("--no-shield", action="store_true", help="attack the unshielded vehicle only")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (cma, reactive)")
    parser.add_argument("--segments", type=_int_at_least(1), default=None, help="cma: command segments (default 10)")
    parser.add_argument(
        "--segment-steps",
        type=_int_at_least(1),
        default=None,
        help="cma: control steps per segment (default 25 = 0.5 s)",
    )
    parser.add_argument(
        "--search-start", action="store_true", help="cma: also search the start (at rest, >= 0.6 m from every surface)"
    )
    parser.add_argument(
        "--restarts",
        type=_int_at_least(1),
        default=None,
        help="cma: independent searches, each in the room of its own seed (default 1)",
    )
    parser.add_argument(
        "--seconds", type=_positive_float, default=None, help="ppo, reactive: episode length in s (default 10)"
    )


def _load_mapping(flag: str, text: str) -> dict[str, Any]:
    """A JSON object given inline, or a .json/.yaml file holding one."""
    if text.lstrip().startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{flag}: not valid JSON ({exc})") from None
    else:
        path = Path(text)
        if not path.is_file():
            raise ValueError(f"{flag} {text}: no such file (give a JSON object or a .json/.yaml file)")
        if path.suffix.lower() == ".json":
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{flag} {text}: not valid JSON ({exc})") from None
        else:
            from aca_gym.config import load_yaml

            data = load_yaml(path)
    if not isinstance(data, dict):
        raise ValueError(f"{flag}: must be a JSON/YAML object (mapping), got {type(data).__name__}")
    return data


def _load_room(text: str) -> dict[str, Any]:
    data = _load_mapping("--room", text)
    room = data.get("room", data) if "size" not in data else data
    if not isinstance(room, dict):
        raise ValueError(f"--room {text}: 'room' must be a mapping with size and obstacles")
    from aca_gym.room import RoomConfig

    try:
        return RoomConfig.coerce(room).to_dict()
    except (ValueError, TypeError) as exc:
        raise ValueError(f"--room {text}: {exc}") from None


def _perception_label(result: dict[str, Any]) -> str:
    """`` (sensed, sensor lidar)`` for a sensed shield, `` (sensor X)`` for a sensor alone, else empty."""
    sensor = result.get("sensor")
    if result.get("shield") is not None and result.get("perception") == "sensed":
        return f" (sensed, sensor {sensor})"
    return f" (sensor {sensor})" if sensor is not None else ""


def format_attack(result: dict[str, Any]) -> str:
    """The short table of ``aca-gym attack``: rollouts, collisions and least clearance per run."""
    head = (
        f"attack {result['method']} on {result['scenario']}{' (room given)' if 'room' in result else ''}, "
        f"vehicle {result['vehicle']}, shield {result['shield'] or 'off'}{_perception_label(result)}"
        f"{', settings ' + result['shield_hash'] if result.get('shield_hash') else ''}"
        f", seed {result['seed']}, budget {result['budget']}"
    )
    lines = [head, f"{'run':12s} {'rollouts':>9s} {'collisions':>11s} {'min_clearance':>14s}"]
    rows = []
    if result["shield"] is not None:
        rows.append(("shielded", result))
    if result.get("unshielded") is not None:
        rows.append(("unshielded", result["unshielded"]))
    for label, run in rows:
        lines.append(
            f"{label:12s} {run['rollouts']:9d} {run['collisions']:11d} {format_fixed(run['min_clearance'], 3, 12)} m"
        )
    w = result["worst"]
    lines.append(
        f"worst: seed {w['seed']}, {w['steps']} steps, clearance {format_fixed(w['clearance'])} m, "
        f"collision {'yes' if w['collision'] else 'no'}"
    )
    return "\n".join(lines)


def run_attack(args: argparse.Namespace) -> int:
    """Run ``aca-gym attack`` from parsed arguments; print the table, write ``--json``; exit status 0, or 130
    on Ctrl-C (the rollouts that finished printed and written, ``"interrupted": true``)."""
    import os

    from aca_gym.agents.adversary import attack
    from aca_gym.agents.backends import backend_from_args
    from aca_gym.atomic import write_json_atomic
    from aca_gym.cli import check_outputs

    check_outputs(json=("json", args.json))
    backend, address, jobs = backend_from_args(args)
    jobs = jobs or (1 if backend == "serial" else os.cpu_count() or 1)
    room = _load_room(args.room) if args.room else None
    disturbances = _load_mapping("--disturbances", args.disturbances) if args.disturbances else None
    if disturbances is not None:
        from aca_gym.agents.adversary import check_disturbances

        try:
            disturbances = check_disturbances(disturbances)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"--disturbances: {exc}") from None
    if args.sensor is not None:
        from aca_gym.sensor_config import SensorConfig

        try:
            SensorConfig.load(args.sensor)
        except (ValueError, TypeError, OSError) as exc:
            raise ValueError(f"--sensor {args.sensor}: {exc}") from None
    method_flags = {
        "cma": ("segments", "segment_steps", "restarts", "search_start"),
        "ppo": ("seconds",),
        "reactive": ("seconds",),
    }
    options: dict[str, Any] = {}
    for name in ("segments", "segment_steps", "restarts", "search_start", "seconds"):
        value = getattr(args, name)
        if value in (None, False):
            continue
        if name not in method_flags[args.method]:
            raise ValueError(f"--{name.replace('_', '-')} does not apply to --method {args.method}")
        options[name] = value

    from aca_gym.agents.adversary import AttackInterrupted
    from aca_gym.agents.progress import step_bar

    searches = 1 if args.no_shield else 2
    bar = step_bar(not args.no_progress and args.method != "ppo", searches * args.budget, f"attack {args.method}")

    def progress(line: str) -> None:
        sys.stderr.write(line + "\n")

    from aca_gym.numba_cache import announce_cold_cache

    announce_cold_cache()
    interrupted = False
    try:
        result = attack(
            args.method,
            scenario=args.scenario,
            room=room,
            vehicle=args.vehicle,
            shield=args.shield,
            disturbances=disturbances,
            budget=args.budget,
            seed=args.seed,
            jobs=jobs,
            backend=backend,
            address=address,
            shielded=not args.no_shield,
            progress=progress,
            perception=args.perception,
            sensor=args.sensor,
            on_rollout=lambda rollout: bar(1),
            **options,
        )
    except AttackInterrupted as exc:
        result, interrupted = exc.result, True
    finally:
        bar(0, close=True)
    if result is not None:
        print(format_attack(result))
        if args.json is not None:
            write_json_atomic(args.json, result)
            print(f"wrote {args.json}")
    if interrupted:
        baseline = (result or {}).get("unshielded") if (result or {}).get("shield") is not None else None
        kept = (result or {}).get("rollouts", 0) + (baseline or {}).get("rollouts", 0)
        sys.stderr.write(f"aca-gym attack: interrupted; {kept} finished rollouts kept\n")
        return 130
    return 0


def add_replay_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``aca-gym replay`` on ``parser``."""
    parser.add_argument("path", metavar="OUT.json", help="an attack result (aca-gym attack --json) or a flight record")
    parser.add_argument("--no-shield", action="store_true", help="replay the recorded commands without the shield")
    parser.add_argument("--video", default=None, metavar="FILE.mp4|gif", help="record the replay")
    parser.add_argument(
        "--shield",
        default=None,
        metavar="CONFIG",
        help="flight records: replay with this shield config on at every step",
    )


def run_replay(args: argparse.Namespace) -> int:
    """Run ``aca-gym replay``: print ``clearance X.XXX m``, whether it collided and which shield flew (name
    and settings hash); exit status 0."""
    from aca_gym.agents.adversary import load_attack_json, replay
    from aca_gym.agents.runs import format_shield_flown
    from aca_gym.cli import check_outputs

    check_outputs(video=args.video)
    data = load_attack_json(args.path)
    from aca_gym.agents.flight import is_flight

    if is_flight(data):
        from aca_gym.agents.fly_cli import run_flight_replay

        return run_flight_replay(args)
    if args.shield is not None:
        raise ValueError("--shield applies to a flight record (FLIGHT.json), not to an attack result")
    out = replay(data, shielded=False if args.no_shield else None, video=args.video)
    recorded = "" if out["recorded"] is None else f", recorded {format_fixed(out['recorded'])} m"
    print(
        f"clearance {format_fixed(out['clearance'])} m  collision {'yes' if out['collision'] else 'no'}  "
        f"({format_shield_flown(out)}, {out['steps']} steps{recorded})"
    )
    if args.video is not None:
        print(f"wrote {args.video}")
    return 0
