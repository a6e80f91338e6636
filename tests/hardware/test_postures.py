"""The posture table of the 19 actuations."""

from __future__ import annotations

import pytest

from shared_control.errors import UnknownLabelError
from shared_control.hardware import (
    DEFAULT_LIMITS,
    DEFAULT_POSTURES,
    HOLD,
    RELAX_ANGLES,
    TIGHTEN,
    TIGHTEN_STEP_DEG,
    resolve_postures,
    tighten,
)

PAPER_ACTUATIONS = (
    "open_hand", "relax", "power_grasp", "closed_pinch", "open_pinch", "key_grip",
    "finger_point", "l_grip", "wrist_flex", "wrist_extend", "wrist_pronate", "wrist_supinate",
    "two_finger_closed_pinch", "tripod_grip", "hook_grip", "spherical_grip", "tighten_grip",
    "hold", "release",
)


def test_table_covers_the_19_actuations():
    assert set(DEFAULT_POSTURES) == set(PAPER_ACTUATIONS)
    assert len(DEFAULT_POSTURES) == 19


def test_postures_are_valid_and_distinct():
    fixed = {n: p for n, p in DEFAULT_POSTURES.items() if not isinstance(p, str)}
    for name, angles in fixed.items():
        assert len(angles) == 5, name
        assert all(isinstance(a, int) and 0 <= a <= 180 for a in angles), name
    # Grips must differ from each other once clamped (release is open_hand by design).
    clamped = {
        n: tuple(min(max(a, lo), hi) for a, (lo, hi) in zip(p, DEFAULT_LIMITS, strict=True))
        for n, p in fixed.items() if n != "release"
    }
    assert len(set(clamped.values())) == len(clamped)
    assert DEFAULT_POSTURES["release"] == DEFAULT_POSTURES["open_hand"]
    assert DEFAULT_POSTURES["relax"] == RELAX_ANGLES


def test_wrist_motions_hold_and_tighten_is_a_behaviour():
    for name in ("wrist_flex", "wrist_extend", "wrist_pronate", "wrist_supinate", "hold"):
        assert DEFAULT_POSTURES[name] == HOLD
    assert DEFAULT_POSTURES["tighten_grip"] == TIGHTEN


def test_tighten_closes_engaged_fingers_only():
    assert tighten((120, 0, 170, 170, 30)) == (120 + TIGHTEN_STEP_DEG, 0, 180, 180, 30)
    assert tighten((175, 45, 44, 0, 0), step_deg=10) == (180, 55, 44, 0, 0)


def test_resolve_with_a_profile_vocabulary_and_overrides():
    table = resolve_postures(["relax", "my_grip", "hold"], {"my_grip": [10, 20, 30, 40, 50.0]})
    assert list(table) == ["relax", "my_grip", "hold"]
    assert table["my_grip"] == (10, 20, 30, 40, 50)
    assert resolve_postures(None, {"power_grasp": "hold"})["power_grasp"] == HOLD


def test_resolve_names_every_missing_actuation():
    with pytest.raises(UnknownLabelError, match=r"'grip_a'.*'grip_b'"):
        resolve_postures(["relax", "grip_a", "grip_b"])


@pytest.mark.parametrize(
    "bad", ["squeeze", (1, 2, 3), (0, 0, 0, 0, 181), (0, 0, 0, 0, 1.5), (0, 0, 0, 0, "x"), 5],
)
def test_resolve_rejects_malformed_overrides(bad):
    with pytest.raises(ValueError, match="my_grip"):
        resolve_postures(None, {"my_grip": bad})
