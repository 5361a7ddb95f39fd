"""Real-time factor of ``aca-gym fly`` and where its wall time goes: per PyBullet call, per client kind.

Run by hand under a display (the PyBullet GUI opens):

    xvfb-run -a -s "-screen 0 1280x800x24" .venv/bin/python benchmarks/fly_realtime.py \
        [--scenario default] [--seconds 4] [--no-shield] [--hold Up|none] [--runs 3]

``--hold KEY`` holds that key with xdotool from the moment the loop starts (Up flies toward +x, the wall x =
Lx, so the shield intervenes; without the shield it hits the wall and ``q`` ends the session a second after
``--seconds``); ``none`` flies hands off.  Every PyBullet function the fly loop, the env
and the viewer call is wrapped with a timer, split by the client it was called on (``gui`` or
``direct``).  Prints the machine's load average, each run's real-time factor, the median, and a table of
calls, total seconds and milliseconds per call.  Speed is measured here, never asserted in a test.
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")

from aca_gym.agents.fly import fly  # noqa: E402
from aca_gym.envs._pybullet import pybullet as p  # noqa: E402

STATS_ENV = "ACA_FLY_REALTIME_STATS"
TIMED = (
    "stepSimulation",
    "applyExternalForce",
    "applyExternalTorque",
    "getBasePositionAndOrientation",
    "getBaseVelocity",
    "resetBasePositionAndOrientation",
    "resetBaseVelocity",
    "getKeyboardEvents",
    "resetDebugVisualizerCamera",
    "addUserDebugText",
    "addUserDebugLine",
    "removeUserDebugItem",
    "configureDebugVisualizer",
    "isConnected",
)


class CallTimer:
    """Wraps pybullet functions; accumulates (calls, seconds) per (function, client kind)."""

    def __init__(self) -> None:
        self.stats: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0, 0.0])
        self.kinds: dict[int, str] = {}
        self.originals = {name: getattr(p, name) for name in TIMED}

    def kind(self, client: int) -> str:
        if client not in self.kinds:
            try:
                method = self.originals_info(client)
            except p.error:
                return "?"
            self.kinds[client] = "gui" if method == p.GUI else "direct"
        return self.kinds[client]

    @staticmethod
    def originals_info(client: int) -> int:
        return p.getConnectionInfo(physicsClientId=client)["connectionMethod"]

    def install(self) -> None:
        for name, original in self.originals.items():
            setattr(p, name, self._wrap(name, original))

    def uninstall(self) -> None:
        for name, original in self.originals.items():
            setattr(p, name, original)

    def reset(self) -> None:
        self.stats.clear()

    def rows(self) -> list[list]:
        """``[function, client kind, calls, seconds]`` per entry."""
        return [[name, kind, int(calls), float(sec)] for (name, kind), (calls, sec) in self.stats.items()]

    def _wrap(self, name: str, original: Any) -> Any:
        stats, kind = self.stats, self.kind

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                entry = stats[(name, kind(kwargs.get("physicsClientId", 0)))]
                entry[0] += 1
                entry[1] += time.perf_counter() - t0

        return timed


def _hold(key: str, seconds: float) -> subprocess.Popen:
    """Focus the Bullet window, hold ``key`` (xdotool; ``none``: no key) for ``seconds`` + 1 s, then press
    ``q`` (ends the session after a collision, when the flight stops before ``--seconds``), in the background."""
    if shutil.which("xdotool") is None:
        raise SystemExit("the benchmark needs xdotool (apt-get install -y xdotool)")
    down, up = ("", "") if key == "none" else (f"xdotool keydown {key}; ", f"xdotool keyup {key}; ")
    script = (
        'win=$(xdotool search --sync --name Bullet | head -1); xdotool windowfocus --sync "$win"; '
        f"{down}sleep {seconds + 1.0:g}; {up}xdotool key q"
    )
    return subprocess.Popen(["bash", "-c", script], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--no-shield", action="store_true")
    parser.add_argument("--hold", default="Up", help="key to hold (xdotool name) or 'none'")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rtfs: list[float] = []
    walls = 0.0
    print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    for run in range(args.runs):
        holder: list[subprocess.Popen] = []

        def ready(holder: list = holder) -> None:
            TIMER.reset()
            holder.append(_hold(args.hold, args.seconds))

        stats_file = tempfile.NamedTemporaryFile(suffix=".json", delete=False).name
        os.environ[STATS_ENV] = stats_file  # the window process (spawned: it imports this file) writes there
        result = fly(
            scenario=args.scenario,
            shield=None if args.no_shield else "default",
            seconds=args.seconds,
            seed=args.seed,
            out=lambda line: None,
            ready=ready,
        )
        for proc in holder:
            proc.kill()  # the window is gone: its q is not needed
            proc.wait(timeout=10)
        if args.hold != "none":
            subprocess.run(["xdotool", "keyup", args.hold], check=False)
        with open(stats_file) as f:
            viewer_stats = json.load(f)
        os.unlink(stats_file)
        rtfs.append(result.real_time_factor)
        walls += result.wall_seconds
        rec = result.record
        print(
            f"run {run}: real-time factor {result.real_time_factor:.3f}  steps {result.steps}  late {result.late_steps}"
            f"  wall {result.wall_seconds:.2f} s  interventions {rec['interventions']}  collision {rec['collision']}"
            f"  load {os.getloadavg()[0]:.2f}"
        )
    TIMER.uninstall()
    shield = "off" if args.no_shield else "on"
    print(
        f"{args.scenario}, shield {shield}, hold {args.hold}, {args.seconds:g} s: median real-time factor "
        f"{statistics.median(rtfs):.3f} (runs {', '.join(f'{r:.3f}' for r in rtfs)})"
    )
    _table("per PyBullet call, last run, flying process (from the start of the loop):", TIMER.rows())
    _table("per PyBullet call, last run, window process (whole run):", viewer_stats)


def _table(title: str, rows: list) -> None:
    print(title)
    print(f"  {'function':34s} {'client':6s} {'calls':>7s} {'total s':>8s} {'ms/call':>8s}")
    for name, kind, calls, seconds in sorted(rows, key=lambda row: -row[3]):
        print(f"  {name:34s} {kind:6s} {calls:7d} {seconds:8.3f} {1e3 * seconds / max(calls, 1):8.3f}")


# Installed on import: in this process and in the window process that ``fly`` spawns (which imports this
# file as ``__mp_main__``); the window process writes its table to the file named by STATS_ENV at exit.
TIMER = CallTimer()
TIMER.install()
if os.environ.get(STATS_ENV):  # set only for the window process
    atexit.register(lambda: Path(os.environ[STATS_ENV]).write_text(json.dumps(TIMER.rows())))


if __name__ == "__main__":
    main()
