"""ActuationPolicy: dwell, reflexes and grip protection on hand-made recall streams."""

from __future__ import annotations

import pytest
from control_fakes import FakeProfile

from shared_control.control import ActuationPolicy, release_subtasks, start_actuation


class Profile(FakeProfile):
    """The fake profile plus an opening actuation in a release step."""

    actuations = (*FakeProfile.actuations, "release")

    def actuation(self, adl, subtask, force_state):
        if subtask == "tilt":  # the release step: opens on contact
            return "release" if force_state != "no_contact" else "open_hand"
        return super().actuation(adl, subtask, force_state)


def run(policy, frames):
    r = policy.start(Profile(), ("pour",))
    return [r.decide(*f) for f in frames]


def test_release_subtasks_follow_the_profile():
    assert release_subtasks(Profile(), "pour", ("open_hand", "release")) == {"reach", "tilt"}


def test_dwell_holds_a_flicker_and_passes_a_lasting_change():
    f = [("power_grasp", False, "pour", "grasp", "touch", 0.9)] * 3
    flick = [("open_hand", False, "pour", "reach", "touch", 0.9)]
    out = run(ActuationPolicy(dwell_frames=3), f + flick + f + flick * 4)
    sent = [a for a, _ in out]
    # first actuation after the start also waits its dwell (the hand holds until then)
    assert sent[:3] == ["hold", "hold", "power_grasp"]
    assert sent[3] == "power_grasp"  # one-frame flicker: not sent
    assert sent[7:9] == ["power_grasp", "power_grasp"] and sent[9] == "open_hand"
    assert run(ActuationPolicy(dwell_frames=1), flick)[0] == ("open_hand", "")


def test_force_reflex_within_a_subtask_is_immediate():
    grasp = [("power_grasp", False, "pour", "grasp", "touch", 0.9)] * 5
    out = run(ActuationPolicy(dwell_frames=5),
              [*grasp, ("hold", False, "pour", "grasp", "gripping", 0.9)])
    assert out[-1] == ("hold", "")  # grasp -> hold on contact: a reflex, sent at once
    out = run(ActuationPolicy(dwell_frames=5),
              [*grasp, ("relax", False, "pour", "grasp", "no_contact", 0.9)])
    assert out[-1] == ("power_grasp", "")  # opening is never a reflex: it dwells


@pytest.mark.parametrize(
    ("subtask", "conf", "expect"),
    [("grasp", 0.9, ("hold", "protect_grip")),  # not a release step: never opens when held
     ("tilt", 0.4, ("hold", "protect_grip")),  # a release step, but unsure
     ("tilt", 0.8, ("release", ""))],  # a confident release step
)
def test_grip_protection(subtask, conf, expect):
    pol = ActuationPolicy(protect_grip=True, release_confidence=0.6,
                          opening=["open_hand", "release"])
    out = run(pol, [("release", False, "pour", subtask, "gripping", conf)])
    assert out[-1] == expect
    # without contact the same actuation is fine
    free = run(pol, [("open_hand", False, "pour", "grasp", "no_contact", conf)])
    assert free[-1] == ("open_hand", "")


@pytest.mark.parametrize("through_touch", [False, True])
def test_hold_through_touch_protects_a_light_pinch_until_the_hand_lets_go(through_touch):
    pol = ActuationPolicy(release_confidence=0.6, opening=["open_hand", "release"],
                          hold_through_touch=through_touch)
    held = ("hold", False, "pour", "grasp", "gripping", 0.9)
    pinch = ("release", False, "pour", "grasp", "touch", 0.9)  # a held lace reads as touch
    free = ("open_hand", False, "pour", "grasp", "no_contact", 0.9)
    out = run(pol, [held, pinch, pinch, free, pinch])
    want = ("hold", "protect_grip") if through_touch else ("release", "")
    assert out[1] == out[2] == want
    # after a no_contact the hand has let go: a touch alone is not a hold
    assert out[4] == ("release", "")
    # a touch that never followed a hold is not one either
    assert run(pol, [pinch])[0] == ("release", "")


def test_a_safe_decision_is_sent_at_once_and_restarts_the_dwell():
    out = run(ActuationPolicy(dwell_frames=2),
              [("power_grasp", False, "pour", "grasp", "touch", 0.9)] * 2
              + [(None, True, None, None, None, 0.0)]
              + [("power_grasp", False, "pour", "grasp", "touch", 0.9)] * 2)
    assert [a for a, _ in out] == ["hold", "power_grasp", "hold", "hold", "power_grasp"]


OPENING = ("open_hand", "release")


def test_start_actuation_weighs_each_adls_first_subtasks():
    prof = Profile()
    # both ADLs begin with their reach (open_hand): certain
    first = {"pour": [1.0, 0.0, 0.0], "wipe": [1.0, 0.0, 0.0]}
    assert start_actuation(prof, first, OPENING) == ("open_hand", 1.0)
    # half of the mass on pour's grasp (power_grasp): open_hand keeps 0.75
    half = {"pour": [0.5, 0.5, 0.0], "wipe": [1.0, 0.0, 0.0]}
    assert start_actuation(prof, half, OPENING) == ("open_hand", 0.75)
    # the most probable start closes the hand: no start actuation
    grasp = {"pour": [0.0, 1.0, 0.0], "wipe": [0.0, 1.0, 0.0]}
    assert start_actuation(prof, grasp, OPENING) == (None, 1.0)
    # an opening start below 0.5 is not enough (wipe: open_hand, power_grasp, wrist_flex)
    act, p = start_actuation(prof, {"wipe": [0.4, 0.3, 0.3]}, OPENING)
    assert act is None and p == pytest.approx(0.4)
    assert start_actuation(prof, {}, OPENING) == (None, 0.0)
    with pytest.raises(ValueError, match="distribution over the 3 sub-tasks"):
        start_actuation(prof, {"pour": [1.0, 0.0]}, OPENING)
    with pytest.raises(ValueError, match="distribution"):
        start_actuation(prof, {"pour": [0.0, 0.0, 0.0]}, OPENING)


def test_warm_up_sends_the_start_actuation_only_with_nothing_in_the_hand():
    first = {"pour": [1.0, 0.0, 0.0]}
    warming = (None, True, None, None, "no_contact", 0.0, True)
    touching = (None, True, None, None, "touch", 0.0, True)
    other_fault = (None, True, None, None, "no_contact", 0.0, False)
    live = ("open_hand", False, "pour", "reach", "no_contact", 0.9)
    r = ActuationPolicy(dwell_frames=3, opening=OPENING).start(Profile(), ("pour",), first)
    out = [r.decide(*f) for f in (warming, touching, warming, other_fault, warming, live)]
    assert [a for a, _ in out] == ["open_hand", "hold", "open_hand", "hold", "open_hand",
                                   "open_hand"]
    # the hand is already open when the warm-up ends: the recalled open_hand needs no dwell
    assert out[-1] == ("open_hand", "")
    # warmup="safe", or no first sub-tasks given: the safe actuation, as before
    for pol, init in ((ActuationPolicy(opening=OPENING, warmup="safe"), first),
                      (ActuationPolicy(opening=OPENING), None)):
        r = pol.start(Profile(), ("pour",), init)
        assert r.decide(*warming) == ("hold", "")


def test_bad_parameters():
    for bad in (dict(dwell_frames=0), dict(release_confidence=2.0), dict(opening="open_hand"),
                dict(protect_grip=1), dict(hold_through_touch="yes"), dict(warmup="open")):
        with pytest.raises(ValueError):
            ActuationPolicy(**bad).check()
    with pytest.raises(ValueError, match="not in profile"):
        ActuationPolicy(opening=["fly"]).start(Profile(), ("pour",))
