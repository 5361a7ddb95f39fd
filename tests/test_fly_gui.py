"""``aca-gym fly`` for real: the PyBullet GUI under Xvfb, the Up arrow held by xdotool toward the wall x = Lx.

Needs ``xvfb-run``, ``xdotool`` and ImageMagick's ``import`` (``apt-get install -y xvfb xdotool imagemagick``;
``.ci/run`` installs them).  The flight is recorded, then replayed headless (DIRECT): the clearances must
equal the GUI flight's bit for bit, and without the shield the same stick input hits the wall.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from aca_gym.agents.flight import describe_replay, load_flight, replay_flight

ROOM = "size: [2.5, 2.5, 2.5]\nobstacles: []\n"
SECONDS = 3.0
# Bounds (s) on the flight process and on each xdotool/import call of the driver.
FLY_TIMEOUT, STEP_TIMEOUT = 180, 30
# The HUD's text colours (agents/fly.py): the green "SHIELD ON" header and the blue operator line.
HUD_GREEN, HUD_BLUE = (25, 204, 51), (51, 102, 255)


def _tools() -> None:
    missing = [tool for tool in ("xvfb-run", "xdotool", "import") if shutil.which(tool) is None]
    assert not missing, f"the GUI test needs {missing}: apt-get install -y xvfb xdotool imagemagick"


@pytest.fixture(scope="module")
def gui_flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    _tools()
    tmp = tmp_path_factory.mktemp("fly")
    (tmp / "room.yaml").write_text(ROOM)
    flight, ready = tmp / "flight.json", tmp / "ready"
    shots = [tmp / f"fly{k}.png" for k in (1, 2, 3, 4, 5)]
    # Every step is bounded, so a stuck step fails the test within minutes with its output: the flight gets
    # FLY_TIMEOUT s (then SIGABRT, on which Python's faulthandler prints every thread's stack to err.txt),
    # each xdotool/import call STEP_TIMEOUT s, and the flight is killed if the driver exits early.
    driver = textwrap.dedent(
        f"""
        set -e
        timeout -s ABRT {FLY_TIMEOUT} "{sys.executable}" -X faulthandler -m aca_gym.agents.fly_cli \\
            --room "{tmp / "room.yaml"}" --seconds {SECONDS} --seed 2 --record "{flight}" --ready-file "{ready}" \\
            > "{tmp / "out.txt"}" 2> "{tmp / "err.txt"}" &
        pid=$!
        trap 'kill $pid 2>/dev/null || true' EXIT
        win=$(timeout {FLY_TIMEOUT} xdotool search --sync --name "Bullet" | head -1)
        for i in $(seq 600); do [ -f "{ready}" ] && break; sleep 0.2; done
        timeout {STEP_TIMEOUT} xdotool windowfocus --sync "$win"
        xdotool keydown Up
        sleep 1.2
        timeout {STEP_TIMEOUT} import -window "$win" "{shots[0]}"
        sleep 0.4
        timeout {STEP_TIMEOUT} import -window "$win" "{shots[1]}"
        sleep 0.4
        timeout {STEP_TIMEOUT} import -window "$win" "{shots[2]}"
        sleep 0.2
        # the flight may have ended by now: the first three shots are enough
        timeout {STEP_TIMEOUT} import -window "$win" "{shots[3]}" || true
        sleep 0.2
        timeout {STEP_TIMEOUT} import -window "$win" "{shots[4]}" || true
        status=0
        wait $pid || status=$?
        xdotool keyup Up || true
        exit $status
        """
    )
    try:
        run = subprocess.run(
            ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "bash", "-c", driver],
            capture_output=True,
            text=True,
            timeout=FLY_TIMEOUT + 8 * STEP_TIMEOUT,
        )
        returncode, stderr = run.returncode, run.stderr
    except subprocess.TimeoutExpired as stuck:
        returncode, stderr = "timeout", str(stuck.stderr)
    out = (tmp / "out.txt").read_text() if (tmp / "out.txt").exists() else ""
    err = (tmp / "err.txt").read_text() if (tmp / "err.txt").exists() else ""
    assert returncode == 0, f"fly under xvfb failed ({returncode}): {stderr[-2000:]}\nout: {out}\nerr: {err[-4000:]}"
    return {"path": flight, "record": json.loads(flight.read_text()), "shots": shots, "out": out}


def test_up_arrow_flies_toward_plus_x_and_the_shield_stops_it(gui_flight: dict) -> None:
    rec = gui_flight["record"]
    actions = np.asarray(rec["actions"])
    positions = np.asarray(rec["positions"])
    assert rec["steps"] == len(actions) == round(SECONDS / rec["control_dt"])
    held = actions[:, 2] == 1.0
    assert held.mean() > 0.5, "the held Up arrow did not reach the flight as full pitch"
    assert np.all(actions[:, :2] == 0.0)
    assert positions[-1, 0] - positions[0, 0] > 0.3, "the vehicle did not move toward +x"
    assert abs(positions[-1, 1] - positions[0, 1]) < 0.1
    assert any(rec["intervened"]), "the shield never intervened on the way to the wall"
    assert rec["collision"] is False and min(rec["clearance"]) > 0.0
    assert "real-time factor" in gui_flight["out"]


def test_gui_flight_replays_headless_bit_for_bit(gui_flight: dict) -> None:
    data = load_flight(gui_flight["path"])
    same = replay_flight(data)
    assert same.identical and same.flight.clearance == data["clearance"]
    assert same.flight.positions == data["positions"]
    unshielded = replay_flight(data, shield=False)
    assert unshielded.collision
    assert "without the shield you would have hit the wall x = Lx at" in describe_replay(data, unshielded)


def _near(image: np.ndarray, colour: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    return np.all(np.abs(image.astype(int) - np.array(colour)) <= tol, axis=-1)


def test_screenshot_shows_the_hud(gui_flight: dict) -> None:
    import imageio.v2 as imageio

    # The window redraws one HUD item per pass (each PyBullet debug-draw call waits for the render thread,
    # docs/fly.md), so one shot may catch a row being replaced, and under load the HUD lags: three to five
    # shots 0.2-0.4 s apart, the most complete one.
    images = [np.asarray(imageio.imread(path))[:, :, :3] for path in gui_flight["shots"] if path.exists()]
    assert len(images) >= 3
    h, w, _ = images[0].shape
    corners = [image[: int(0.45 * h), : int(0.6 * w)] for image in images]  # the HUD's corner: text only
    best = int(np.argmax([_near(c, HUD_GREEN).sum() + _near(c, HUD_BLUE).sum() for c in corners]))
    hud, rest = corners[best], images[best][int(0.55 * h) :, :]
    # Each row in some shot (a row being replaced is missing from one shot, not from all of them).
    assert max(_near(c, HUD_GREEN).sum() for c in corners) > 30, "no green 'SHIELD ON' text in the HUD corner"
    assert max(_near(c, HUD_BLUE).sum() for c in corners) > 30, "no blue operator-command text in the HUD corner"
    dark = np.all(hud < 60, axis=-1).sum()
    assert dark > 200, "no dark HUD text (clearance, |du|) in the HUD corner"
    assert np.std(rest.astype(float)) > 1.0, "the scene below the HUD is blank"


def test_docs_screenshot_is_small() -> None:
    png = Path(__file__).resolve().parents[1] / "docs" / "img" / "fly.png"
    assert png.is_file() and png.stat().st_size < 200_000


def _run_under_xvfb(driver: str, tmp: Path) -> tuple[object, str]:
    try:
        run = subprocess.run(
            ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "bash", "-c", driver],
            capture_output=True,
            text=True,
            timeout=2 * FLY_TIMEOUT + 8 * STEP_TIMEOUT,
        )
        return run.returncode, run.stdout + run.stderr
    except subprocess.TimeoutExpired as stuck:
        return "timeout", str(stuck.stderr)


def test_seconds_end_a_crashed_flight_and_sigterm_writes_the_record(tmp_path: Path) -> None:
    # 1. Unshielded, Up held: the vehicle hits the wall x = Lx after about 1.2 s, and --seconds 2.5 still
    #    ends the session (it used to wait for q).  2. No --seconds: SIGTERM after the window is up ends the
    #    flight, writes --record and exits with 143.
    _tools()
    (tmp_path / "room.yaml").write_text(ROOM)
    crash, term = tmp_path / "crash.json", tmp_path / "term.json"
    fly = f'timeout -s ABRT {FLY_TIMEOUT} "{sys.executable}" -X faulthandler -m aca_gym.agents.fly_cli'
    driver = textwrap.dedent(
        f"""
        set -e
        {fly} --room "{tmp_path / "room.yaml"}" --no-shield --seconds 2.5 --seed 2 --record "{crash}" \\
            --ready-file "{tmp_path / "ready1"}" > "{tmp_path / "out1.txt"}" 2>&1 &
        pid=$!
        win=$(timeout {FLY_TIMEOUT} xdotool search --sync --name "Bullet" | head -1)
        timeout {STEP_TIMEOUT} xdotool windowfocus --sync "$win"
        xdotool keydown Up
        wait $pid
        xdotool keyup Up || true
        {fly} --room "{tmp_path / "room.yaml"}" --seed 2 --record "{term}" --ready-file "{tmp_path / "ready2"}" \\
            > "{tmp_path / "out2.txt"}" 2>&1 &
        pid=$!
        for i in $(seq 600); do [ -f "{tmp_path / "ready2"}" ] && break; sleep 0.2; done
        sleep 0.5
        kill -TERM $pid
        status=0
        wait $pid || status=$?
        echo "sigterm status $status"
        """
    )
    returncode, output = _run_under_xvfb(driver, tmp_path)
    logs = "".join(p.read_text() for p in sorted(tmp_path.glob("out*.txt")))
    assert returncode == 0, f"fly under xvfb failed ({returncode}): {output[-2000:]}\n{logs[-4000:]}"
    crashed = json.loads(crash.read_text())
    assert crashed["collision"] is True and crashed["steps"] < round(2.5 / crashed["control_dt"])
    assert np.asarray(crashed["actions"])[-1, 2] == 1.0  # the Up arrow held while the window came up counted
    assert "sigterm status 143" in output
    terminated = json.loads(term.read_text())
    assert terminated["format"] == "aca-gym flight" and terminated["steps"] > 0
    assert "terminated (SIGTERM)" in logs and f"wrote {term}" in logs
    assert not list(tmp_path.glob(".term.json*")), "a temporary file of the atomic write was left behind"
