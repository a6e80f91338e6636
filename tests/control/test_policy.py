"""ActuationPolicy: dwell, reflexes and grip protection on hand-made recall streams."""

from __future__ import annotations

import pytest
from control_fakes import FakeProfile

from shared_control.control import ActuationPolicy, release_subtasks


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


def test_bad_parameters():
    for bad in (dict(dwell_frames=0), dict(release_confidence=2.0), dict(opening="open_hand"),
                dict(protect_grip=1), dict(hold_through_touch="yes")):
        with pytest.raises(ValueError):
            ActuationPolicy(**bad).check()
    with pytest.raises(ValueError, match="not in profile"):
        ActuationPolicy(opening=["fly"]).start(Profile(), ("pour",))
