"""The env reproduces episodes and cluttered rooms recorded earlier (tests/envs/data/reference.npz) bit for bit."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_DATA = Path(__file__).with_name("data")
# make_reference.py lives next to the data; it is imported by path (tests/envs is not a package).
_spec = importlib.util.spec_from_file_location("make_reference", _DATA / "make_reference.py")
make_reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_reference)


@pytest.fixture(scope="module")
def reference():
    with np.load(_DATA / "reference.npz") as data:
        return dict(data)


@pytest.mark.parametrize(
    "extra",
    [{}, {"disturbances": {}}, {"disturbances": {"wind": [0, 0, 0], "gust": 0.0}}],
    ids=["no-argument", "empty-disturbances", "disturbances-all-zero"],
)
@pytest.mark.parametrize("name, scenario, vehicle, seed, steps", make_reference.EPISODES)
def test_recorded_episode_is_reproduced_bit_for_bit(reference, name, scenario, vehicle, seed, steps, extra):
    got = make_reference.record_episode(scenario, vehicle, seed, steps, **extra)
    for key, value in got.items():
        np.testing.assert_array_equal(value, reference[f"{name}_{key}"], err_msg=f"{name}: {key}")


def test_cluttered_rooms_starts_and_goals_are_the_recorded_ones(reference):
    got = make_reference.record_rooms()
    np.testing.assert_array_equal(got["rooms"], reference["rooms"])
    np.testing.assert_array_equal(got["spawns"], reference["spawns"])
