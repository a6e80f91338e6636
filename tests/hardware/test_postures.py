"""The ROB0142's side of the posture truth: flexion <-> servo angles in the calibrated ranges."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from shared_control.data import DEFAULT_POSTURES, FINGERS, HandPosture
from shared_control.hardware import (
    DEFAULT_LIMITS,
    RELAX_ANGLES,
    Rob0142,
    angles_to_flexion,
    flexion_to_angles,
)


def test_limits_and_relax_posture():
    assert len(DEFAULT_LIMITS) == len(RELAX_ANGLES) == len(FINGERS) == 5
    for (lo, hi), relax in zip(DEFAULT_LIMITS, RELAX_ANGLES, strict=True):
        assert 0 <= lo <= relax <= hi <= 180


def test_flexion_spans_each_fingers_calibrated_range():
    assert flexion_to_angles([0] * 5) == tuple(lo for lo, _ in DEFAULT_LIMITS)
    assert flexion_to_angles([1] * 5) == tuple(hi for _, hi in DEFAULT_LIMITS)
    assert flexion_to_angles([0.5] * 5) == (78, 88, 88, 88, 88)  # 77.5 and 87.5 round up
    assert flexion_to_angles([0.5] * 5, [(0, 100)] * 5) == (50,) * 5


@given(st.lists(st.integers(0, 180), min_size=5, max_size=5))
def test_angles_round_trip_through_flexion(angles):
    clamped = tuple(min(max(a, lo), hi) for a, (lo, hi) in zip(angles, DEFAULT_LIMITS, strict=True))
    assert flexion_to_angles(angles_to_flexion(angles)) == clamped


@pytest.mark.parametrize(
    "flexion", [[0.5] * 4, [0.5] * 6, [1.1, 0, 0, 0, 0], [-0.1, 0, 0, 0, 0],
                [float("nan"), 0, 0, 0, 0], [True, 0, 0, 0, 0], ["0.5", 0, 0, 0, 0]],
)
def test_flexion_to_angles_validates(flexion):
    with pytest.raises(ValueError):
        flexion_to_angles(flexion)


def test_every_grip_of_the_truth_is_distinct_on_the_hand():
    hand = Rob0142("loop://", connect=False)
    grips = {n: hand.angles_of(n) for n, p in DEFAULT_POSTURES.items()
             if isinstance(p, HandPosture) and p.moves_fingers}
    assert len(grips) == 12
    assert len(set(grips.values())) == len(grips)
    for name, angles in grips.items():
        assert angles == flexion_to_angles(DEFAULT_POSTURES[name].flexion), name
    assert hand.angles_of("release") == hand.angles_of("open_hand")
