"""ActuationPolicy: grip protection, the fail-safe and the start actuation on hand-made
recall streams."""

from __future__ import annotations

import pytest
from control_fakes import FakeProfile

from shared_control.control import ActuationPolicy
from shared_control.control._policy import release_subtasks, start_actuation


class Profile(FakeProfile):
    """The fake profile plus an opening actuation in a release step."""

    actuations = (*FakeProfile.actuations, "release")

    def actuation(self, adl, subtask, force_state):
        if subtask == "tilt":  # the release step: opens on contact
            return "release" if force_state != "no_contact" else "open_hand"
        return super().actuation(adl, subtask, force_state)


def run(policy, frames):
    r = policy.start(Profile(), ("pour",))
    return [r.send(*f) for f in frames]


def test_release_subtasks_follow_the_profile():
    assert release_subtasks(Profile(), "pour", ("open_hand", "release")) == {"reach", "tilt"}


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


def test_every_change_and_every_safe_decision_goes_at_once():
    grasp = ("power_grasp", False, "pour", "grasp", "touch", 0.9)
    reach = ("open_hand", False, "pour", "reach", "no_contact", 0.9)
    fault = (None, True, None, None, None, 0.0)
    out = run(ActuationPolicy(), [grasp, reach, grasp, fault, grasp])
    assert out == [("power_grasp", ""), ("open_hand", ""), ("power_grasp", ""), ("hold", ""),
                   ("power_grasp", "")]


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
    r = ActuationPolicy(opening=OPENING).start(Profile(), ("pour",), first)
    out = [r.send(*f) for f in (warming, touching, warming, other_fault, warming, live)]
    assert [a for a, _ in out] == ["open_hand", "hold", "open_hand", "hold", "open_hand",
                                   "open_hand"]
    # without the first sub-tasks there is no start actuation: the safe one goes
    r = ActuationPolicy(opening=OPENING).start(Profile(), ("pour",), None)
    assert r.send(*warming) == ("hold", "")


def test_bad_parameters():
    for bad in (dict(release_confidence=2.0), dict(opening="open_hand"), dict(protect_grip=1)):
        with pytest.raises(ValueError):
            ActuationPolicy(**bad).check()
    with pytest.raises(ValueError, match="not in profile"):
        ActuationPolicy(opening=["fly"]).start(Profile(), ("pour",))
