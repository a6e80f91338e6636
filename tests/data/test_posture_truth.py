"""The posture truth shared by the simulation and the ROB0142 driver (data/_postures.py)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from shared_control.data import (
    DEFAULT_POSTURES,
    ENGAGED_MIN,
    FINGERS,
    POSTURE_FIELDS,
    RELATIVE_ACTUATIONS,
    TIGHTEN_MAX_STEPS,
    TIGHTEN_STEP,
    HandPosture,
    HandState,
    PostureTable,
    default_profile,
    load_postures,
    resolve_postures,
)
from shared_control.errors import ProfileError, UnknownLabelError


@pytest.fixture
def table() -> PostureTable:
    return resolve_postures()


def test_the_table_covers_the_profile_and_names_relative_actuations_once():
    profile = default_profile()
    assert set(DEFAULT_POSTURES) == set(profile.actuations) and len(DEFAULT_POSTURES) == 19
    relative = {n for n, p in DEFAULT_POSTURES.items() if isinstance(p, str)}
    assert relative == set(RELATIVE_ACTUATIONS)
    assert all(DEFAULT_POSTURES[n] == n for n in RELATIVE_ACTUATIONS)
    assert list(resolve_postures(profile.actuations)) == list(profile.actuations)


def test_fields_and_ranges():
    assert FINGERS == ("thumb", "index", "middle", "ring", "little")
    names = [f.name for f in dataclasses.fields(HandPosture)]
    assert names == [*POSTURE_FIELDS, "description"]
    for name, posture in DEFAULT_POSTURES.items():
        if isinstance(posture, str):
            continue
        assert posture.description, name
        for f, (lo, hi) in POSTURE_FIELDS.items():
            v = getattr(posture, f)
            assert v is None or lo <= v <= hi, (name, f)
        # A grip sets every digit; a wrist motion sets no digit.
        assert all(v is None for v in posture.flexion) or None not in posture.flexion, name
    assert DEFAULT_POSTURES["relax"].is_complete
    wrist = ("wrist_flex", "wrist_extend", "wrist_pronate", "wrist_supinate")
    assert not any(DEFAULT_POSTURES[n].moves_fingers for n in wrist)
    grips = {n: p.flexion for n, p in DEFAULT_POSTURES.items()
             if isinstance(p, HandPosture) and p.moves_fingers}
    assert len(set(grips.values())) == len(grips)  # every grip differs in its five flexions


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"thumb": 1.5}, "thumb"), ({"index": -0.1}, "index"), ({"spread": math.nan}, "spread"),
     ({"wrist_flexion": -1.2}, "wrist_flexion"), ({"little": True}, "little"),
     ({"ring": "0.5"}, "ring"), ({"forearm_rotation": math.inf}, "forearm_rotation")],
)
def test_hand_posture_validates_every_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        HandPosture(**kwargs)


def test_hold_keeps_and_a_wrist_motion_keeps_the_digits(table):
    s = table.step(table.start(), "power_grasp")
    assert table.step(s, "hold") == s
    w = table.step(s, "wrist_pronate")
    assert w.posture.flexion == s.posture.flexion and w.grip_name == "power_grasp"
    assert w.posture.forearm_rotation == -0.75
    g = table.step(w, "key_grip")
    assert g.posture.forearm_rotation == -0.75  # grips leave the wrist alone


def test_tighten_closes_engaged_digits_of_the_grip_up_to_the_limit(table):
    s = table.step(table.start(), "finger_point")
    base = s.posture.flexion
    for k in range(1, TIGHTEN_MAX_STEPS + 3):
        s = table.step(s, "tighten_grip")
        assert s.tightened == min(k, TIGHTEN_MAX_STEPS)
    for before, after in zip(base, s.posture.flexion, strict=True):
        if before >= ENGAGED_MIN:
            assert after == pytest.approx(min(1.0, before + TIGHTEN_STEP * TIGHTEN_MAX_STEPS))
        else:
            assert after == before  # the pointing index stays straight
    assert s.posture.thumb_opposition == DEFAULT_POSTURES["finger_point"].thumb_opposition
    # Re-commanding the grip in force keeps the closure; another grip starts from zero.
    assert table.step(s, "finger_point") == s
    assert table.step(s, "power_grasp").tightened == 0


def test_release_opens_the_digits_only(table):
    s = table.step(table.step(table.start(), "wrist_flex"), "tripod_grip")
    s = table.step(s, "tighten_grip")
    r = table.step(s, "release")
    assert r.posture.flexion == DEFAULT_POSTURES["open_hand"].flexion
    assert r.posture.thumb_opposition == s.posture.thumb_opposition
    assert r.posture.wrist_flexion == 0.86
    assert r.grip is None and r.tightened == 0
    # Tightening after a release starts from the open hand, whose digits are not engaged.
    assert table.step(r, "tighten_grip").posture.flexion == r.posture.flexion


def test_state_needs_a_complete_posture(table):
    with pytest.raises(ValueError, match="thumb"):
        HandState(HandPosture(index=0.3))
    assert table.start(HandPosture(index=0.3)).posture.index == 0.3
    with pytest.raises(UnknownLabelError, match="'fly'"):
        table.step(table.start(), "fly")


def test_overrides_extend_and_replace():
    t = resolve_postures(
        ["relax", "my_grip", "squeeze", "power_grasp", "hold"],
        {"my_grip": {"thumb": 0.2, "index": 0.8, "description": "mine"},
         "squeeze": "tighten_grip", "power_grasp": [1, 1, 1, 1, 1]},
    )
    assert list(t) == ["relax", "my_grip", "squeeze", "power_grasp", "hold"]
    assert t["my_grip"] == HandPosture(thumb=0.2, index=0.8)
    assert t.description("my_grip") == "mine"
    assert t.relative("squeeze") == "tighten_grip" and t.relative("my_grip") is None
    assert t["power_grasp"].flexion == (1.0,) * 5
    s = t.step(t.step(t.start(), "my_grip"), "squeeze")
    assert s.posture.index == pytest.approx(0.8 + TIGHTEN_STEP)
    assert s.posture.middle == DEFAULT_POSTURES["relax"].middle  # my_grip leaves it alone


def test_bad_overrides_are_all_named():
    bad = {"Bad Name": {"thumb": 0.1}, "a": {"thumb": 2}, "b": {"fist": 1}, "c": "squeeze",
           "d": [0.1, 0.2], "e": {}, "hold": "release", "f": 3, "g": {"index": "x"}}
    with pytest.raises(ProfileError) as info:
        resolve_postures(None, bad)
    text = str(info.value)
    for part in ("postures.Bad Name", "postures.a.thumb", "postures.b.fist", "'squeeze'",
                 "postures.d", "postures.e", "postures.hold", "postures.f", "postures.g.index"):
        assert part in text, part
    assert len(info.value.problems) == 9
    assert isinstance(info.value, ValueError)
    with pytest.raises(ProfileError):
        resolve_postures(None, [("a", 1)])  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        resolve_postures("relax")


def test_missing_postures_are_named():
    with pytest.raises(UnknownLabelError, match=r"'grip_a'.*'grip_b'"):
        resolve_postures(["relax", "grip_a", "grip_b"])


def test_load_postures_from_toml(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        '[postures.my_grip]\nthumb = 0.5\nindex = 1\n\n[postures]\nsqueeze = "tighten_grip"\n'
    )
    overrides = load_postures(path)
    assert overrides == {"my_grip": HandPosture(thumb=0.5, index=1.0), "squeeze": "tighten_grip"}
    assert resolve_postures(["my_grip", "squeeze"], overrides)["squeeze"] == "tighten_grip"
    for text, match in [("[postures.x]\nthumb = 7\n", "postures.x.thumb"),
                        ("x = 1\n", r"no \[postures\]"), ("[postures\n", "invalid TOML")]:
        path.write_text(text)
        with pytest.raises(ProfileError, match=match) as info:
            load_postures(path)
        assert str(path) in str(info.value)
    with pytest.raises(ProfileError, match="cannot read"):
        load_postures(tmp_path / "absent.toml")
