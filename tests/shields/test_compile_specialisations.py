"""The first run compiles each kernel once: no second specialisation for a literal argument (a literal 1
in a call made numba compile rollout_states, candidate_states and the brakes under them twice, about 6 s
of the cold compile; docs/shield.md, "First-run compile")."""

import numpy as np

from aca_gym.agents.factory import make_env


def test_a_shielded_flight_into_a_wall_compiles_no_literal_specialisation():
    from aca_gym.shields import fallback, model

    env = make_env("paper_boundary", shield=True, episode_seconds=3.0)
    try:
        env.reset(seed=0, options={"position": [5.0, 2.5, 1.5]})
        for _ in range(150):  # full pitch at the wall 1 m away: interventions, fallbacks and their checks
            *_, terminated, truncated, _ = env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))
            if terminated or truncated:
                break
    finally:
        env.close()
    kernels = {
        "rollout_states": model.rollout_states,
        "_integrate_into": model._integrate_into,
        "candidate_states": fallback.candidate_states,
        "braking_states": fallback.braking_states,
        "gentle_brake_states": fallback.gentle_brake_states,
    }
    assert kernels["rollout_states"].signatures, "the flight ran the compiled model"
    literal = {name: [str(s) for s in k.signatures if "Literal" in str(s)] for name, k in kernels.items()}
    assert not any(literal.values()), literal
