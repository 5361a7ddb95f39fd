"""SB3 PPO training speed from a user's own script: torch's default threads against one thread.

    python benchmarks/torch_threads.py              # 3 rounds, 4,096 timed steps each, 2 shielded envs
    python benchmarks/torch_threads.py --rounds 1 --steps 2048

Each round runs one fresh process per setting (the two alternate, so load on a shared machine hits them
alike): ``make_vec_env`` (DummyVecEnv) of 2 ``ACAShield(gym.make("ACARoom-v0"))`` envs, PPO ``MlpPolicy``
with ``n_steps=512``, ``batch_size=64``, 1,024 warm-up steps (compilation, first rollouts), then ``--steps``
timed steps.  Prints the frames per second of each run and the median per setting.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys

CHILD = """
import sys, time, warnings
import torch
if {one}:
    torch.set_num_threads(1)
import gymnasium as gym
import aca_gym
from aca_gym.shields import ACAShield
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
warnings.simplefilter("ignore")
vec = make_vec_env(lambda: ACAShield(gym.make("ACARoom-v0")), n_envs=2, seed=0)
model = PPO("MlpPolicy", vec, n_steps=512, batch_size=64, seed=0, device="cpu", verbose=0)
model.learn(1024)
started = time.perf_counter()
model.learn({steps})
print(torch.get_num_threads(), {steps} / (time.perf_counter() - started))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="processes per setting (3)")
    parser.add_argument("--steps", type=int, default=4096, help="timed PPO steps per process (4096)")
    args = parser.parse_args()
    if args.rounds < 1 or args.steps < 1:
        parser.error("--rounds and --steps must be >= 1")
    fps: dict[str, list[float]] = {"default": [], "one thread": []}
    for _ in range(args.rounds):
        for label, one in (("default", False), ("one thread", True)):
            code = CHILD.format(one=one, steps=args.steps)
            done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
            threads, rate = done.stdout.split()
            fps[label].append(float(rate))
            print(f"{label} ({threads} threads): {float(rate):,.0f} fps", flush=True)
    for label, rates in fps.items():
        print(f"median {label}: {statistics.median(rates):,.0f} fps over {len(rates)} runs")


if __name__ == "__main__":
    main()
