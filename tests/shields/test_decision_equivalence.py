"""The filter's decisions on recorded states equal those of the code they were recorded with.

``tests/shields/data/decisions.npz`` holds 2,583 decisions (2,353 interventions, 54 fallbacks) of 12 seeded
shielded episodes of reckless operators (6 scenarios, both vehicles, the default and the paper's config),
recorded with central-difference sensitivities by ``python benchmarks/decision_speed.py --record`` (commit
5cd2825).  Each episode's facets are stored with it, so the replay needs no simulator.

Times to collision are compared to 1e-9 s, not bit for bit: the rollout's arithmetic may be reordered
(e.g. a polynomial evaluated by another scheme), which moves a crossing by a few ulp.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import decision_speed  # noqa: E402


@pytest.fixture(scope="module")
def recorded():
    return decision_speed.load()


def _kinds(data):
    flags = data["flags"]
    return int(np.sum(flags[:, 0] == 0)), int(np.sum((flags[:, 0] == 1) & (flags[:, 1] == 0))), int(flags[:, 1].sum())


def test_the_recording_covers_pass_through_interventions_and_fallbacks(recorded):
    passes, interventions, fallbacks = _kinds(recorded)
    assert passes >= 100 and interventions >= 2000 and fallbacks >= 20
    assert len({m["config"] for m in decision_speed.json.loads(str(recorded["meta"]))}) == 2


def test_central_differences_reproduce_the_recorded_decisions_to_1e_9(recorded):
    """With the recorded code's sensitivities and fallback candidates every change since (compiled iteration,
    solver, compiled fallback) is exact."""
    out = decision_speed.replay_decisions(recorded, sensitivities="central", recorded_fallback=True)
    assert np.array_equal(out["flags"], recorded["flags"])
    np.testing.assert_allclose(out["applied"], recorded["applied"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out["ttc"], recorded["ttc"], rtol=0, atol=1e-9)


def test_forward_sensitivities_differ_only_by_the_truncation_error_of_central_differences(recorded):
    """Forward-mode G is the exact derivative; central differences with fd_step 1e-3 are off by O(h^2),
    up to ~5e-7 in G, which moves the applied command by at most ~1e-5 and changes no decision's kind,
    constraint count or active set size (docs/shield.md, "Speed")."""
    out = decision_speed.replay_decisions(recorded, recorded_fallback=True)
    assert np.array_equal(out["flags"], recorded["flags"])
    np.testing.assert_allclose(out["ttc"], recorded["ttc"], rtol=0, atol=1e-9)  # detection does not use G
    diff = np.abs(out["applied"] - recorded["applied"]).max(axis=1)
    assert diff.max() <= 2e-5
    assert np.all(diff[recorded["flags"][:, 0] == 0] == 0.0)  # pass-through is untouched


def test_todays_fallback_candidates_change_only_fallback_decisions(recorded):
    """The tilt-square corners and the sideways turns (Failure classes (f)) and the gentle candidates (class (m))
    add fallback candidates: the pass-through and QP decisions stay exactly as recorded, no decision changes its
    kind, and the changed fallback decisions are a minority (7 of 54 after (f), 11 of 54 after (m))."""
    new = decision_speed.replay_decisions(recorded, sensitivities="central")
    assert np.array_equal(new["flags"][:, :2], recorded["flags"][:, :2])
    fallback = recorded["flags"][:, 1] == 1
    changed = np.abs(new["applied"] - recorded["applied"]).max(axis=1) > 1e-9
    assert not np.any(changed & ~fallback)
    assert 0 < changed.sum() <= 0.25 * fallback.sum()


def test_old_code_reads_its_own_shield_configs_and_this_trees_scenarios(tmp_path):
    """``decision_speed.py --old DIR``: the old ``shields/`` loads the checkout's shield configs and models (a field
    added since is unknown to it), and both sides fly this tree's scenarios and vehicles."""
    old = tmp_path / "old"
    (old / "configs" / "shields").mkdir(parents=True)
    (old / "configs" / "shields" / "default.yaml").write_text("tau: 1.0\n")
    merged = decision_speed.old_configs(old, tmp_path / "out")
    assert (merged / "shields" / "default.yaml").read_text() == "tau: 1.0\n"
    assert not (merged / "shields" / "paper.yaml").exists()  # the folder is the checkout's, not a mix
    here = decision_speed.ROOT / "configs"
    assert (merged / "scenarios" / "default.yaml").read_bytes() == (here / "scenarios" / "default.yaml").read_bytes()
    assert (merged / "models").is_dir()  # the checkout has none: this tree's are kept
