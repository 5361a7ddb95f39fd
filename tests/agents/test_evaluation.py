"""The one evaluation loop, on the real env: operators crash unshielded, the shield stops them, seeds repeat."""

import numpy as np
import pytest

from aca_gym.agents.evaluation import evaluate, summarize_run
from aca_gym.agents.factory import make_env
from aca_gym.agents.operators import operator_names
from aca_gym.agents.policies import load_policy
from aca_gym.agents.runs import evaluate_runs

#: The scenario in which each reckless operator's target exists (obstacles for reckless-obstacle).
SCENARIO = {name: "paper_boundary" for name in operator_names(reckless_only=True)}
SCENARIO["reckless-obstacle"] = "default"
SCENARIO["reckless-beeline"] = "default"


@pytest.mark.parametrize("name", operator_names(reckless_only=True))
def test_reckless_operators_crash_an_unshielded_vehicle_4_episodes(name):
    """4 seeded episodes of 10 s per reckless operator without the shield: at least 3 collide."""
    env = make_env(SCENARIO[name], shield=False, episode_seconds=10.0)
    records = evaluate(env, load_policy(name, env), episodes=4, seed=100)
    env.close()
    collided = sum(r.collision for r in records)
    if name == "reckless-beeline":  # flies at the goal: crashes only when something is in the way
        assert collided >= 1
    else:
        assert collided >= 3, f"{name}: only {collided} of 4 episodes collided"


@pytest.mark.parametrize("name", ["reckless-wall", "reckless-corner", "reckless-floor"])
def test_shield_stops_the_crashes_3_episodes(name):
    """3 seeded episodes of 6 s with the shield (and the same seeds without): 0 vs >= 2 collisions."""
    runs, _ = evaluate_runs(
        name, episodes=3, seed=7, scenario="paper_boundary", shields=(True, False), episode_seconds=6.0
    )
    shielded, unshielded = runs
    assert shielded["shield"] == "default" and unshielded["shield"] is None
    assert shielded["collision_episodes"] == 0
    assert unshielded["collision_episodes"] >= 2
    assert shielded["intervention_rate"] > 0 and shielded["delta_u_norm"]["max"] > 0
    assert shielded["min_clearance"] > 0


def test_same_seed_same_episode_bit_for_bit():
    def run():
        env = make_env("default", shield=True, episode_seconds=3.0)
        rec = evaluate(env, load_policy("reckless-random", env), episodes=2, seed=11)
        env.close()
        return rec

    a, b = run(), run()
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra.positions, rb.positions)
        np.testing.assert_array_equal(ra.applied, rb.applied)
        assert ra.episode_return == rb.episode_return


def test_summary_counts_match_the_records():
    env = make_env("paper_boundary", shield=False, episode_seconds=4.0)
    records = evaluate(env, load_policy("reckless-ceiling", env), episodes=3, seed=0)
    env.close()
    run = summarize_run(records, policy="reckless-ceiling", scenario="paper_boundary", shield=False, seed=0)
    assert run["steps"] == sum(r.steps for r in records)
    assert run["collision_episodes"] == sum(r.collision for r in records)
    assert run["collision_rate_ucb95"] >= run["collision_rate"]
    assert all(r.positions.shape == (r.steps + 1, 3) for r in records)


def test_episodes_must_be_positive():
    env = make_env("paper_boundary", shield=False)
    with pytest.raises(ValueError, match="episodes"):
        evaluate(env, load_policy("hover", env), episodes=0)
    env.close()


def test_clearances_that_round_to_zero_print_without_a_sign():
    from aca_gym.agents.evaluation import EpisodeRecord, format_table
    from aca_gym.agents.runs import format_episode_line

    rec = EpisodeRecord(seed=0, steps=3, min_clearance=-0.0002, delta_u_norms=np.zeros(3))
    run = summarize_run([rec], policy="p", scenario="s", shield=False, seed=0)
    table = format_table([run])
    assert "-0.000" not in table and table.splitlines()[1].split()[-2] == "0.000"
    line = format_episode_line(rec, 0)
    assert "-0.000" not in line and "min clearance   0.000 m" in line
    assert format_table([{**run, "min_clearance": -0.0123}]).splitlines()[1].split()[-2] == "-0.012"


def test_step_tally_counts_control_steps_behind_action_repeat():
    """One tally for plain steps, shielded steps and ActionRepeat's aggregated substeps."""
    from aca_gym.agents.evaluation import StepTally
    from aca_gym.agents.wrappers import ActionRepeat

    env = ActionRepeat(make_env("paper_boundary", shield=True, episode_seconds=4.0), 4)
    env.reset(seed=0, options={"position": [5.0, 2.5, 1.5]})
    direct = StepTally()
    for _ in range(5):  # full pitch at the wall 1 m away: the shield intervenes
        *_, info = env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))
        du = direct.add(info)
        assert du == info["substeps"]["delta_u_norm_sum"]
    env.close()
    assert direct.steps == 20 and 0 < direct.intervened <= 20 and direct.delta_u_norm_sum > 0
    plain = StepTally()
    plain.add(
        {"collision": True, "clearance": -0.01, "shield": {"intervened": True, "fallback": False, "delta_u_norm": 0.5}}
    )
    plain.add({"collision": False, "clearance": 0.2, "is_success": True})
    assert (plain.steps, plain.intervened, plain.fallback, plain.delta_u_norm_sum) == (2, 1, 0, 0.5)
    assert plain.collision and plain.success and plain.min_clearance == -0.01


def test_action_repeat_reports_the_least_clearance_of_its_substeps():
    """Red team 13: behind ActionRepeat info["clearance"] was the last substep's, so evaluate's min_clearance
    read up to 3.8 mm more than was flown. Unshielded, moving at 1.5 m/s toward the wall with full pitch away
    from it, 4 substeps per step: the clearance falls and rises again inside an agent step."""
    from aca_gym.agents.wrappers import ActionRepeat

    repeat = ActionRepeat(make_env("paper_boundary", shield=False, episode_seconds=4.0), 4)
    plain = make_env("paper_boundary", shield=False, episode_seconds=4.0)
    options = {"position": [5.0, 2.5, 1.5], "velocity": [1.5, 0.0, 0.0]}
    repeat.reset(seed=0, options=options)
    plain.reset(seed=0, options=options)
    action = np.array([0.0, 0.0, -1.0], dtype=np.float32)
    hidden = 0
    for _ in range(20):
        *_, info = repeat.step(action)
        substeps = [plain.step(action)[-1]["clearance"] for _ in range(info["substeps"]["steps"])]
        assert info["clearance"] == min(substeps)
        hidden += min(substeps) < substeps[-1]
    repeat.close()
    plain.close()
    assert hidden > 0, "some agent step passed closer than where it ended"


def test_run_episode_stops_at_max_steps_and_a_deferred_ctrl_c_stops_between_steps():
    from aca_gym.agents.evaluation import EvaluationInterrupted, run_episode
    from aca_gym.agents.interrupts import DeferredInterrupt

    env = make_env("default", shield=False)
    policy = load_policy("hover", env)
    assert run_episode(env, policy, 0, max_steps=7).steps == 7
    with DeferredInterrupt() as interrupt:
        interrupt.requested = True  # as the SIGINT handler does
        with pytest.raises(KeyboardInterrupt):
            run_episode(env, policy, 0, interrupt=interrupt)
    env.close()
    assert isinstance(EvaluationInterrupted([]), KeyboardInterrupt)
