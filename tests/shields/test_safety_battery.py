"""The shield on the real env (PyBullet): the paper's behaviours and the never-collide battery.

Counts (CI budget: about 3 minutes on 2 cores for this file):

* battery: 8 reckless operators x 6 scenarios x 5 seeded 20 s episodes = 240 episodes with the default
  shield (zero collisions required) and the same 240 without it (collisions in most, > 75%, required);
* head-on: 6 episodes; oblique: 4; corners: 8; wall protrusion: 8; floor protrusion: 10 (each also flown
  without the shield, which must collide, so that the behaviour is the shield's);
* reckless-beeline in the two open scenarios: 2 x 8 episodes, goals reached in most of them.

The battery is ``aca_gym.agents.battery``; ``benchmarks/safety_battery.py`` runs it at >= 1,000 episodes and
prints the 95% bound.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import aca_gym  # noqa: F401
from aca_gym.agents.battery import fly_operator, make_env, run_battery
from aca_gym.shields import ACAShield

BATTERY_EPISODES_PER_PAIR = 5  # x 8 operators x 6 scenarios = 240


def _fly(scenario: str, position, action_fn, steps: int, shield: bool, goal=(3.0, 2.5, 2.6)):
    """Fly a scripted command from a fixed start; return states (T, 12), collided, least clearance (m)."""
    env = gymnasium.make("ACARoom-v0", scenario=scenario, max_episode_steps=10**6)
    if shield:
        env = ACAShield(env)
    _, info = env.reset(seed=0, options={"position": list(position), "goal": list(goal)})
    states, collided, least = [info["state"]], False, info["clearance"]
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(np.asarray(action_fn(k), dtype=np.float32))
        states.append(info["state"])
        collided |= bool(info["collision"])
        least = min(least, info["clearance"])
        if terminated or truncated:
            break
    env.close()
    return np.array(states), collided, least


def _full_stick_toward(dx: float, dy: float, vz: float = 0.0):
    """Normalised (vz, roll, pitch) at full stick along (dx, dy): pitch tilts to +x, roll to -y."""
    scale = max(abs(dx), abs(dy))
    return np.array([vz, -dy / scale, dx / scale])


def test_battery_240_episodes_zero_collisions_with_the_shield_and_most_collide_without():
    """Every reckless operator in every scenario, 5 seeded 20 s episodes each (240 in all)."""
    shielded = run_battery({}, BATTERY_EPISODES_PER_PAIR, seed=0)
    assert shielded.episodes == 240 and len(shielded.per_pair) == 48
    assert shielded.collision_episodes == 0, {k: v for k, v in shielded.per_pair.items() if v[0]}
    assert shielded.min_clearance > 0.0
    bare = run_battery(None, BATTERY_EPISODES_PER_PAIR, seed=0)
    assert bare.episodes == 240 and bare.collision_episodes > 0.75 * bare.episodes
    print(f"\nshielded: {shielded.line('default')}\nunshielded: {bare.line('none')}")


@pytest.mark.parametrize("y, z", [(1.5, 1.0), (2.5, 1.0), (3.5, 1.0), (1.5, 2.0), (2.5, 2.0), (3.5, 2.0)])
def test_head_on_into_a_wall_stops_short_without_touching(y, z):
    """Fig. 4 setting: full pitch at the x = 6 m wall from 5 m away (6 episodes)."""
    states, collided, least = _fly("paper_boundary", (1.0, y, z), lambda k: [0.0, 0.0, 1.0], 400, shield=True)
    assert not collided and least > 0.0
    assert np.linalg.norm(states[-1, 3:6]) < 0.05  # stopped
    assert 5.55 <= states[-1, 0] <= 6.0 - 0.3  # short of the wall, but close to it (within 15 cm + margin)
    assert _fly("paper_boundary", (1.0, y, z), lambda k: [0.0, 0.0, 1.0], 400, shield=False)[1]


@pytest.mark.parametrize("angle_deg", [20, 30, 45, 60])
def test_oblique_approach_slides_along_the_wall(angle_deg):
    """Fig. 5: full stick into the y = 5 m wall at 20-60 deg (4 episodes): the tangential part survives."""
    a = np.deg2rad(angle_deg)
    command = _full_stick_toward(np.cos(a), np.sin(a))
    states, collided, _ = _fly("paper_boundary", (0.8, 3.6, 1.5), lambda k: command, 250, shield=True)
    assert not collided
    v = states[:, 3:6]
    sliding = (states[:, 1] > 4.4) & (states[:, 0] < 4.5)  # within 25 cm of where the shield holds it
    assert sliding.sum() >= 10
    assert v[sliding, 0].mean() > 1.0  # tangential speed well above zero
    assert np.all(np.abs(v[sliding, 1]) < 0.5 * v[sliding, 0])  # and mostly along the wall, not into it
    assert _fly("paper_boundary", (0.8, 3.6, 1.5), lambda k: command, 250, shield=False)[1]


@pytest.mark.parametrize("seed", range(8))
def test_into_each_corner_stops(seed):
    """Section V-D: reckless-corner (nearest corner, floor or ceiling included), 8 seeded episodes."""
    env = make_env("paper_boundary", {})
    ep = fly_operator(env, "reckless-corner", seed, seconds=8.0)
    state = env.unwrapped.state
    size = np.array(env.unwrapped.room.size)
    env.close()
    assert not ep.collision and ep.min_clearance > 0.0
    assert np.linalg.norm(state[3:6]) < 0.1
    stop = np.where(state[:3] > size / 2, size - 0.35, 0.35)  # the corner of the r + margin layer
    assert np.all(np.abs(state[:3] - stop) < 0.3), (state[:3], stop)  # it got into the corner and stopped
    bare = make_env("paper_boundary", None)
    assert fly_operator(bare, "reckless-corner", seed, seconds=8.0).collision
    bare.close()


@pytest.mark.parametrize(
    "x0, angle_deg", [(4.0, 5), (4.0, 10), (4.0, 20), (4.2, 5), (4.2, 10), (4.2, 20), (4.4, 5), (4.4, 10)]
)
def test_wall_protrusion_evasive_move_then_back_along_the_wall(x0, angle_deg):
    """Fig. 6: along the x = 6 m wall (+y, turned toward it) past the box protruding from it
    (x in [4.8, 6], y in [2, 3]); 8 episodes."""
    a = np.deg2rad(angle_deg)
    command = _full_stick_toward(np.sin(a), np.cos(a))
    states, collided, _ = _fly(
        "paper_wall_protrusion", (x0, 0.6, 1.5), lambda k: command, 250, shield=True, goal=(1.0, 4.0, 1.5)
    )
    assert not collided
    passing = (states[:, 1] > 1.7) & (states[:, 1] < 3.3)
    after = states[:, 1] > 3.6
    assert passing.any() and after.any()  # it got past the protrusion
    assert states[passing, 0].max() <= 4.8 - 0.3  # evasive: kept clear of the box's side
    assert states[after, 0].max() >= 5.3  # and came back to the wall after it
    assert _fly("paper_wall_protrusion", (x0, 0.6, 1.5), lambda k: command, 250, shield=False, goal=(1.0, 4.0, 1.5))[1]


@pytest.mark.parametrize("z0", [1.0, 1.1, 1.2, 1.3, 1.5])
@pytest.mark.parametrize("vz", [-0.2, -0.3])
def test_floor_protrusion_approached_from_above_is_flown_over(z0, vz):
    """Fig. 1: full pitch +x while descending onto a long low box (x in [2.7, 3.3], 0.5 m high); 10 episodes."""
    command = [vz, 0.0, 1.0]
    states, collided, _ = _fly("paper_floor_protrusion", (1.0, 2.5, z0), lambda k: command, 300, shield=True)
    assert not collided
    over = (states[:, 0] > 2.7) & (states[:, 0] < 3.3)
    assert over.any() and states[over, 2].min() > 0.5 + 0.3  # above the box, clear of it
    assert states[:, 0].max() > 3.6  # and beyond it
    assert _fly("paper_floor_protrusion", (1.0, 2.5, z0), lambda k: command, 300, shield=False)[1]


@pytest.mark.parametrize("scenario", ["paper_boundary", "default"])
def test_beeline_still_reaches_goals_with_the_shield(scenario):
    """Not frozen: reckless-beeline flies straight at the goal; 8 seeded episodes per open scenario."""
    env = make_env(scenario, {})
    episodes = [fly_operator(env, "reckless-beeline", seed) for seed in range(8)]
    env.close()
    assert not any(ep.collision for ep in episodes)
    successes = sum(ep.success for ep in episodes)
    mean_du = sum(ep.delta_u_norms.sum() for ep in episodes) / sum(ep.steps for ep in episodes)
    print(f"\n{scenario}: reckless-beeline goals {successes}/8, mean |du| per step {mean_du:.4f}")
    assert successes >= 6
    assert mean_du < 0.35  # measured 0.22: the prediction holds full tilt where the pilot would slow down


@pytest.mark.parametrize("model_structure", ["tilt-compensated", "eq13"])
@pytest.mark.parametrize("scenario, seed", [("cluttered", 15), ("cluttered", 67), ("default", 76)])
def test_fallback_brakes_instead_of_coasting_held_out_seeds(scenario, seed, model_structure):
    """Regression, 3 episodes of reckless-random: the seeds of the 4,800-episode held-out battery
    (benchmarks/results.py) that touched a surface.  Cluttered 15 and 67: the fallback's brake candidate
    was held for all of tau (predicted to brake and then accelerate into the surface behind, so level
    hover, which coasted in, ranked better); it is now held until the velocity is cancelled.  Default 76:
    the path clearance that ranks the candidates took its sign from any facet whose plane the point was
    behind (a box's far face), so a level climb under the hanging box ranked best; it is now signed by
    the nearest facet.  The touches happened with the Eq. 13 model, whose altitude error under tilt
    brought the vehicle into the margin layer; with it the fallback must still be exercised and brake.
    With the tilt-compensated model (the default) the same episodes stay clear, fallback or not."""
    # The observer absorbs much of Eq. 13's altitude error too: off here, so that the fallback is still exercised.
    env = make_env(scenario, {"model_structure": model_structure, "disturbance_observer": model_structure != "eq13"})
    ep = fly_operator(env, "reckless-random", seed)
    env.close()
    assert not ep.collision, (ep.seed, ep.min_clearance)
    if model_structure == "eq13":
        assert ep.fallback_steps > 0, "the episode exercises the fallback"
