"""``aca-gym fly``: argparse wiring around :func:`aca_gym.agents.fly.fly`, and ``aca-gym replay`` of a flight.

Importing this module imports nothing heavy (argparse and typing only).  Bad input raises a one-line
``ValueError`` naming the flag.

    aca-gym fly [--scenario NAME | --room FILE] [--vehicle V] [--no-shield] [--shield CONFIG]
                [--input keyboard|gamepad] [--input-config YAML] [--seconds S] [--record FLIGHT.json] [--seed K]
    aca-gym replay FLIGHT.json [--no-shield] [--shield CONFIG]

Also runnable as ``python -m aca_gym.agents.fly_cli [fly options]``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aca_gym.arg_types import int_at_least
from aca_gym.arg_types import positive_float as _positive_float

__all__ = [
    "FLY_HELP",
    "SIGTERM_STATUS",
    "add_fly_arguments",
    "run_fly",
    "add_flight_replay_arguments",
    "run_flight_replay",
    "main",
]

FLY_HELP = "fly the quadrotor yourself (keyboard or gamepad) in the PyBullet GUI, behind the shield"


_seed = int_at_least(0)


def add_fly_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``aca-gym fly`` on ``parser``."""
    parser.add_argument("--scenario", default="default", help="bundled scenario name or YAML path (default: default)")
    parser.add_argument("--room", default=None, metavar="FILE.yaml", help="a room YAML replacing the scenario's")
    parser.add_argument(
        "--vehicle", default=None, metavar="NAME", help="vehicle name or YAML (default: the scenario's)"
    )
    parser.add_argument("--no-shield", action="store_true", help="start with the shield off (h switches it on)")
    parser.add_argument(
        "--shield", default="default", metavar="CONFIG", help="shield config name or YAML path (default: default)"
    )
    parser.add_argument("--input", default="keyboard", choices=("keyboard", "gamepad"), help="input device")
    parser.add_argument(
        "--input-config",
        default=None,
        metavar="YAML",
        help="input mapping (default: configs/input/keyboard.yaml or gamepad.yaml)",
    )
    parser.add_argument(
        "--seconds",
        type=_positive_float,
        default=None,
        help="end the session after S s, also after a collision or the goal (default: until q)",
    )
    parser.add_argument("--record", default=None, metavar="FLIGHT.json", help="write the flight (atomically)")
    parser.add_argument("--seed", type=_seed, default=0, help="seed of the room, start and goal (default 0)")
    # For scripted drivers (the GUI test): touched once the window is up and the loop starts.
    parser.add_argument("--ready-file", default=None, help=argparse.SUPPRESS)


#: The exit status after SIGTERM (128 + the signal's number, as a shell reports it), once ``--record`` is written.
SIGTERM_STATUS = 128 + 15


def run_fly(args: argparse.Namespace, ready: Any = None) -> int:
    """Run ``aca-gym fly`` from parsed arguments; write ``--record`` (atomically).

    Returns
    -------
    int
        Exit status: 0, or :data:`SIGTERM_STATUS` when SIGTERM ended the flight (the record is written
        first).
    """
    from aca_gym.atomic import check_output_path, write_json_atomic

    if args.record is not None:
        if Path(args.record).suffix.lower() != ".json":
            raise ValueError(f"--record {args.record}: the file must end in .json")
        check_output_path(args.record)
    room = None
    if args.room is not None:
        from aca_gym.agents.attack_cli import _load_room

        room = _load_room(args.room)
    from aca_gym.agents.fly import fly

    ready_file = getattr(args, "ready_file", None)
    if ready is None and ready_file is not None:

        def ready() -> None:
            Path(ready_file).touch()

    result = fly(
        scenario=args.scenario,
        room=room,
        vehicle=args.vehicle,
        shield=None if args.no_shield else args.shield,
        shield_config=args.shield,
        device=args.input,
        input_config=args.input_config,
        seconds=args.seconds,
        seed=args.seed,
        ready=ready,
    )
    if args.record is not None:
        write_json_atomic(args.record, result.record)
        print(f"wrote {args.record}", flush=True)
    return SIGTERM_STATUS if result.terminated else 0


def add_flight_replay_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``aca-gym replay FLIGHT.json`` (a subset of the replay command's)."""
    parser.add_argument("path", metavar="FLIGHT.json", help="a flight recorded with aca-gym fly --record")
    parser.add_argument("--no-shield", action="store_true", help="replay the operator's commands without the shield")
    parser.add_argument(
        "--shield", default=None, metavar="CONFIG", help="replay with this shield config on at every step"
    )


def run_flight_replay(args: argparse.Namespace) -> int:
    """Replay a flight: as recorded (bit for bit), ``--no-shield`` or ``--shield CONFIG``; print the outcome."""
    from aca_gym.agents.flight import describe_replay, load_flight, replay_flight

    if args.no_shield and getattr(args, "shield", None) is not None:
        raise ValueError("--no-shield and --shield exclude each other")
    if getattr(args, "video", None) is not None:
        raise ValueError("--video does not apply to a flight record (replay it in the GUI with aca-gym fly instead)")
    data = load_flight(args.path)
    shield = False if args.no_shield else None
    result = replay_flight(data, shield=shield, shield_config=getattr(args, "shield", None))
    print(describe_replay(data, result))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m aca_gym.agents.fly_cli``: ``aca-gym fly`` without the top-level CLI."""
    parser = argparse.ArgumentParser(prog="aca-gym fly", description=FLY_HELP)
    add_fly_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_fly(args)
    except (ValueError, TypeError, OSError) as exc:
        sys.stderr.write(f"aca-gym fly: error: {str(exc).splitlines()[0]}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
