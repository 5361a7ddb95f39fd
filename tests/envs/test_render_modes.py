"""``render_mode="human"`` needs a display; without one the env says so and gymnasium's default checker passes.

Each case runs in a fresh interpreter with ``DISPLAY`` unset or set to an X server that does not exist:
PyBullet's GUI connect exits the process from C when it cannot reach a display, so a failure here would
be a dead subprocess, not a failed assertion in this one.
"""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from aca_gym.envs import render, room_env
from aca_gym.envs._pybullet import pybullet as p
from aca_gym.envs.render import gui_problem

_SCRIPT = textwrap.dedent(
    """
    import warnings
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    import aca_gym
    from aca_gym.envs.room_env import ACARoomEnv

    env = gym.make("ACARoom-v0", scenario="paper_boundary", render_width=64, render_height=48).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    print("warnings:", [str(w.message) for w in caught])
    print("modes:", env.metadata["render_modes"])
    try:
        ACARoomEnv("paper_boundary", render_mode="human")
    except ValueError as exc:
        print("error:", exc)
    else:
        print("error: none")
    """
)


def _run(display: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    if display is not None:
        env["DISPLAY"] = display
    return subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=240)


@pytest.mark.parametrize(
    "display, reason", [(None, "DISPLAY is not set"), (":987", "cannot connect to the X server of DISPLAY=':987'")]
)
def test_headless_default_check_env_passes_and_human_is_a_clear_error(display, reason):
    run = _run(display)
    assert run.returncode == 0, run.stderr
    lines = dict(line.split(": ", 1) for line in run.stdout.splitlines() if ": " in line)
    assert lines["warnings"] == "[]"
    assert lines["modes"] == "['rgb_array']"
    assert "render_mode='human' opens the PyBullet GUI, which needs a display" in lines["error"]
    assert reason in lines["error"]


def test_unreachable_display_is_reported_not_fatal(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":986")
    assert gui_problem() == "cannot connect to the X server of DISPLAY=':986'"
    monkeypatch.delenv("DISPLAY")
    assert gui_problem() == "DISPLAY is not set"


def test_with_a_display_human_is_listed_and_opens_the_gui(monkeypatch):
    # No X server here: stand in for one, and record the connect mode instead of opening a window.
    modes = []

    def connect(mode):
        modes.append(mode)
        return p.connect(p.DIRECT)

    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(render, "_x_display_problem", lambda display: None)
    monkeypatch.setattr(room_env, "connect_quietly", connect)
    env = room_env.ACARoomEnv("paper_boundary", render_mode="human")
    assert modes == [p.GUI]
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    env.reset(seed=0)
    assert env.render() is None
    env.step(np.zeros(3, np.float32))
    env.close()
    headless = room_env.ACARoomEnv("paper_boundary")
    assert modes == [p.GUI, p.DIRECT]
    headless.close()
