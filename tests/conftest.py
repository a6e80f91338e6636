"""Fitted fixtures shared by the whole test session (built once, on first use).

``tiny_twin`` is the synthetic twin of one user doing ``open_jar`` and ``drink_from_cup``
three times (seed 0); ``tiny_controller`` is the default controller at small sizes (D = 1024,
168 kernels, random_state 0) fitted on its trials 0 and 1, so trial 2 is held out. Tests
that change a controller copy it first.
"""

from __future__ import annotations

import pytest

TINY_ADLS = ("open_jar", "drink_from_cup")
TINY_DIM = 1024
TINY_KERNELS = 168


@pytest.fixture(scope="session")
def tiny_profile():
    from shared_control.data import default_profile

    return default_profile()


@pytest.fixture(scope="session")
def tiny_twin(tiny_profile):
    from shared_control.data.synthetic import generate

    return generate(tiny_profile, n_subjects=1, n_trials=3, seed=0, adls=list(TINY_ADLS))


@pytest.fixture(scope="session")
def tiny_controller(tiny_profile, tiny_twin):
    from shared_control.control import SharedController

    return SharedController(tiny_profile, dim=TINY_DIM, n_kernels=TINY_KERNELS,
                            random_state=0).fit(tiny_twin.select(trials=[0, 1]))
