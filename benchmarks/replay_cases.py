"""Replay recorded attack cases (a room, a start, faults and the pilot's commands) with and without the shield.

    python benchmarks/replay_cases.py tests/shields/data/wedge_cases.json        # fixed classes: all clear
    python benchmarks/replay_cases.py tests/shields/data/lighter_vehicle_cases.json   # class (n): all clear

A case file is a JSON object ``{name: case}``; a case has ``vehicle``, ``room`` (an inline room spec),
``disturbances``, ``seed`` (the env's reset seed), ``start``, ``velocity`` (m, m/s), ``goal`` (m), ``steps``
(control cycles flown at most), and either ``action`` (one normalised command, held) or ``actions`` (one per
cycle; the last is held after the list ends).  Prints, per case, the shielded and unshielded outcome.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.shields import ACAShield


def load_cases(path: str | Path) -> dict[str, dict[str, Any]]:
    """The cases of a case file, by name (see the module docstring)."""
    cases = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(cases, dict) or not cases:
        raise ValueError(f"{path}: a case file is a non-empty JSON object {{name: case}}")
    return cases


def fly_case(
    case: dict[str, Any], shield: bool = True, config: Any = None, **filter_attributes: Any
) -> tuple[bool, float, int]:
    """(collided, least clearance in m, fallback cycles) of one case; ``config`` is the shield's (a name, a path,
    a mapping or a ``ShieldConfig``; default: ``default``); ``filter_attributes`` are set on the shield's filter
    after the reset (e.g. ``fallback_gentle=False``)."""
    env = gymnasium.make("ACARoom-v0", room=case["room"], vehicle=case["vehicle"], disturbances=case["disturbances"])
    if shield:
        env = ACAShield(env, config=config)
    options = {"position": case["start"], "velocity": case["velocity"], "goal": case["goal"]}
    env.reset(seed=case["seed"], options=options)
    for name, value in filter_attributes.items():
        setattr(env.filter, name, value)
    commands = np.asarray(case["actions"] if "actions" in case else [case["action"]], dtype=np.float32)
    least, fallbacks, info = np.inf, 0, {"collision": False}
    try:
        for k in range(int(case["steps"])):
            _, _, terminated, truncated, info = env.step(commands[min(k, len(commands) - 1)])
            least = min(least, float(info["clearance"]))
            fallbacks += bool(info.get("shield", {}).get("fallback", False))
            if terminated or truncated:
                break
    finally:
        env.close()
    return bool(info["collision"]), least, fallbacks


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", help="a case file (JSON)")
    args = parser.parse_args(argv)
    cases = load_cases(args.cases)
    print("| case | vehicle | shielded: collision | least clearance (m) | fallback cycles | unshielded: collision |")
    print("|---|---|---|---:|---:|---|")
    for name, case in cases.items():
        collided, least, fallbacks = fly_case(case)
        unshielded = fly_case(case, shield=False)[0]
        print(f"| {name} | {case['vehicle']} | {collided} | {least:+.4f} | {fallbacks} | {unshielded} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
