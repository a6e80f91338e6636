"""Fixtures of the simulation tests: one registered environment per module, the paper profile."""

from __future__ import annotations

import gymnasium
import pytest

from shared_control.data import default_profile
from shared_control.sim import ENV_ID


@pytest.fixture(scope="module")
def env():
    """``gymnasium.make(ENV_ID)`` (its time limit applies); a module may define its own."""
    e = gymnasium.make(ENV_ID)
    yield e
    e.close()


@pytest.fixture(scope="module")
def profile():
    return default_profile()
