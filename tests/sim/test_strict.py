"""Strict closed-loop success: every carry stretch held to its end and the object placed.

Also the bulb's socket (the ``screw_in`` loops with the bulb at the hand) and a driver stream
continued across episodes (``reset_driver=False``).
"""

import numpy as np
import pytest

from shared_control.sim import EpisodePlan, OracleController, run_episode
from shared_control.sim._scene import OBJECTS, object_for_adl
from shared_control.sim._script import carry_plan
from shared_control.sim.episode import (
    PLACE_DIST_M,
    _carries_the_object,
    _place_kind,
    habitual_plan,
)


class _Override:
    """The oracle, with the actuation of some frames replaced (``change(decision) -> name``)."""

    def __init__(self, profile, plan, change):
        self.oracle, self.change = OracleController(profile, plan), change

    def reset(self):
        self.oracle.reset()

    def step(self, emg, acc, force_state):
        d = self.oracle.step(emg, acc, force_state)
        name = self.change(d)
        return d if name is None else type(d)(d.frame, name, d.adl, d.subtask, force_state)


def test_place_kind_and_scored_stretches_from_the_profile(profile):
    kinds = {}
    for adl in profile.adls:
        plan = habitual_plan(profile, adl)
        carry = carry_plan(profile, adl, plan.subtasks)
        spec = OBJECTS[object_for_adl(adl)]
        kinds[adl] = _place_kind(profile, adl, plan.subtasks, carry.stretch, spec)
        scored = [_carries_the_object(s, spec) for s in carry.first_subtask]
        # Only the jar's place_cap stretch carries a part the scene lacks (the cap).
        assert scored == [s != "place_cap" for s in carry.first_subtask], adl
    assert kinds == {"open_jar": "hand", "comb_hair": "table", "screw_lightbulb": "socket",
                     "tie_shoelaces": "table", "drink_from_cup": "table",
                     "brush_teeth": "table"}
    # A plan cut inside a carry stretch ends with the object in the hand.
    plan = habitual_plan(profile, "drink_from_cup")
    head = plan.head(plan.subtasks.index("tilt_cup") + 1)
    carry = carry_plan(profile, "drink_from_cup", head.subtasks)
    assert _place_kind(profile, "drink_from_cup", head.subtasks, carry.stretch,
                       OBJECTS["cup"]) == "hand"


def test_lace_let_go_is_a_strict_success_and_never_opening_is_not(env, profile):
    plan = habitual_plan(profile, "tie_shoelaces")
    good = run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=0)
    assert good.success and good.strict_success, (good.place_checks, good.stretches)
    assert good.placed is True and good.place_kind == "table"
    assert good.place_error_m <= PLACE_DIST_M
    assert len(good.stretches) == 2  # pull_tight and pull_loops, both carried to their end
    assert all(st["picked_up"] and st["held_to_end"] for st in good.stretches)
    d = good.to_dict(with_trace=False)
    assert d["strict_success"] is True and d["placed"] is True
    assert set(d["place_checks"]) == {"on_table", "at_rest", "released", "near"}

    # The same episode by a hand that never lets go: every stretch is carried to its end
    # (lenient success), but the lace end comes away with the withdrawn hand.
    never = _Override(profile, plan, lambda d: "hold" if d.actuation in (
        "release", "relax", "open_hand", "open_pinch", "finger_point") else None)
    stuck = run_episode(env, never, plan, profile=profile, seed=0)
    assert stuck.success and not stuck.strict_success
    assert stuck.placed is False and not stuck.place_checks["released"]


def test_letting_go_in_the_air_is_not_a_strict_success(env, profile):
    plan = habitual_plan(profile, "tie_shoelaces")
    first = plan.subtasks.index("hold_loop")
    # The hand opens while the lace end is pulled up, 8 cm above the table, in its stretch.
    # The lace end falls back onto the table, where it still touches the fingertips above it:
    # no drop, and a lenient success, but the stretch was not held up to its end.
    early = _Override(profile, plan, lambda d: "release" if d.frame >= first else None)
    res = run_episode(env, early, plan, profile=profile, seed=0)
    assert res.success and not res.strict_success
    assert res.stretches[0]["picked_up"] and not res.stretches[0]["held_to_end"]


def test_the_bulb_is_screwed_in_with_the_bulb_at_the_hand(env, profile):
    plan = habitual_plan(profile, "screw_lightbulb")
    subs = plan.subtasks
    starts = [i for i in range(len(subs)) if subs[i] == "screw_in" and subs[i - 1] != "screw_in"]
    assert len(starts) >= 2
    seen = {}

    def record(i, loop, decision, truth):
        if i in starts:
            seen[i] = (loop.object_in_hand, loop.object_fixed, loop.object_height_m)

    res = run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=0,
                      on_frame=record)
    # The first screw_in begins with the bulb held up in the hand and put into the socket
    # (insert_bulb pushed it there); every later one finds it still in the socket, at the
    # hand, in the air: the hand twists the bulb, not the air.
    for i in starts:
        in_hand, fixed, height = seen[i]
        assert fixed and in_hand and height > 0.05, (i, seen[i])
    assert res.place_kind == "socket" and res.placed and res.strict_success, res.place_checks


def test_a_bulb_let_go_before_the_socket_is_not_placed(env, profile):
    plan = habitual_plan(profile, "screw_lightbulb")
    first = plan.subtasks.index("raise_to_socket")
    early = _Override(profile, plan, lambda d: "release" if d.frame == first + 5 else None)
    res = run_episode(env, early, plan, profile=profile, seed=0)
    assert not res.strict_success and not res.placed
    assert not res.place_checks["in_fixture"]


class _Counter:
    """A driver that counts its frames and its resets (a stand-in for a session)."""

    def __init__(self, profile, plan):
        self.oracle, self.n_frames, self.resets = OracleController(profile, plan), 0, 0

    def reset(self):
        self.resets += 1
        self.n_frames = 0

    def step(self, emg, acc, force_state):
        self.n_frames += 1
        return self.oracle.step(emg, acc, force_state)


def test_reset_driver_false_continues_the_stream(env, profile, tiny_controller):
    plan = habitual_plan(profile, "open_jar").head(12)
    session = tiny_controller.session()
    run_episode(env, session, plan, profile=profile)
    assert session.n_frames == 12
    run_episode(env, session, plan, profile=profile, reset_driver=False)
    run_episode(env, session, plan, profile=profile, reset_driver=False)
    assert session.n_frames == 36  # one stream through three episodes
    run_episode(env, session, plan, profile=profile)
    assert session.n_frames == 12  # reset by default

    counter = _Counter(profile, plan)
    run_episode(env, counter, plan, profile=profile, reset_driver=False)
    assert counter.resets == 0 and counter.n_frames == 12
    with pytest.raises(ValueError, match="session"):
        run_episode(env, tiny_controller, plan, profile=profile, reset_driver=False)


def test_an_unscored_stretch_does_not_count(env, profile):
    plan = EpisodePlan("open_jar", tuple(["reach_jar"] * 30 + ["grasp_jar"] * 20))
    res = run_episode(env, OracleController(profile, plan), plan, profile=profile)
    # No carry stretch: nothing to place, not a success of either kind.
    assert res.placed is None and res.place_kind is None
    assert not res.success and not res.strict_success
    assert np.isfinite(res.place_tilt_deg or 0.0)
