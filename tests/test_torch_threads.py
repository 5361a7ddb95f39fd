"""A user's script that trains with torch's default threads is warned once; one thread, the CLI: silence."""

import subprocess
import sys
import textwrap

import pytest

SCRIPT = """
import warnings
warnings.simplefilter("always")
import torch
torch.set_num_threads({threads})
import gymnasium as gym
import aca_gym
from aca_gym.shields import ACAShield
from aca_gym.torch_threads import TorchThreadsWarning
env = ACAShield(gym.make("ACARoom-v0", scenario="paper_boundary"))
with warnings.catch_warnings(record=True) as caught:
    env.reset(seed=0)
    env.reset(seed=1)
    gym.make("ACARoom-v0", scenario="paper_boundary").reset(seed=0)
mine = [w for w in caught if issubclass(w.category, TorchThreadsWarning)]
print(len(mine), mine[0].filename if mine else "-", str(mine[0].message) if mine else "-")
"""


def _run(threads: int) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(SCRIPT.format(threads=threads))],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip().split(" ", 2)


def test_default_threads_warn_once_at_the_users_line_with_the_fix():
    count, filename, message = _run(2)
    assert count == "1"
    assert filename == "<string>"  # the user's script, not a library file
    assert "torch runs with 2 threads" in message and "torch.set_num_threads(1)" in message


def test_one_thread_is_silent():
    assert _run(1)[0] == "0"


@pytest.mark.parametrize("child", [False, True])
def test_the_check_is_silent_in_worker_processes_and_without_torch(tmp_path, child):
    code = textwrap.dedent(
        """
        import multiprocessing, sys
        from aca_gym import torch_threads
        def look(queue):
            import torch
            torch.set_num_threads(2)
            queue.put(torch_threads.check_torch_threads())
        if __name__ == "__main__":
            assert torch_threads.check_torch_threads() is False and "torch" not in sys.modules
            if {child}:
                queue = multiprocessing.get_context("spawn").Queue()
                worker = multiprocessing.get_context("spawn").Process(target=look, args=(queue,))
                worker.start(); print(queue.get(timeout=60)); worker.join()
            else:
                import torch
                torch.set_num_threads(2)
                print(torch_threads.check_torch_threads())
        """
    ).format(child=child)
    script = tmp_path / "look.py"  # a file: spawned children re-import the main module
    script.write_text(code)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    # Without torch the first check does not count: the later one in the main process warns.
    assert done.stdout.strip() == ("False" if child else "True")


def test_the_aca_gym_command_is_left_alone(monkeypatch):
    import torch

    from aca_gym import torch_threads

    monkeypatch.setattr(torch_threads, "_looked", False)
    monkeypatch.setattr(sys, "argv", ["/somewhere/.venv/bin/aca-gym", "evaluate"])
    monkeypatch.setattr(torch, "get_num_threads", lambda: 4)
    assert torch_threads.check_torch_threads() is False
    monkeypatch.setattr(torch_threads, "_looked", False)
    monkeypatch.setattr(sys, "argv", ["my_train.py"])
    with pytest.warns(torch_threads.TorchThreadsWarning, match="torch runs with 4 threads"):
        assert torch_threads.check_torch_threads() is True
    assert torch_threads.check_torch_threads() is False  # once per process
