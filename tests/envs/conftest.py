"""Shared helpers for the env tests."""

import pytest

from aca_gym.envs.room_env import ACARoomEnv


@pytest.fixture
def boundary_env():
    env = ACARoomEnv("paper_boundary")
    yield env
    env.close()


@pytest.fixture
def default_env():
    env = ACARoomEnv("default")
    yield env
    env.close()
