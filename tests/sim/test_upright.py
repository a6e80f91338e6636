"""The user carries the mug level: it stays upright in the hand and is set down on its base."""

import numpy as np
import pytest

from shared_control.sim import OracleController, run_episode
from shared_control.sim.episode import habitual_plan


def test_the_mug_is_carried_upright_and_set_down_standing(env, profile):
    # align_handle supinates the pinch on the handle, level_cup pronates it: without the
    # user's arm turning against the roll, the mug was carried tipped 55-70 degrees and
    # set down lying on its side.
    plan = habitual_plan(profile, "drink_from_cup")
    seen = []

    def on_frame(i, loop, decision, truth):
        seen.append((truth.subtask, bool(loop.object_supported), loop.object_height_m,
                     float(np.degrees(loop.object_tilt_rad)), loop.forearm_roll_target_rad,
                     loop.arm_turn_rad))

    last = max(i for i, s in enumerate(plan.subtasks) if s == "place_cup")
    run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=0,
                on_frame=on_frame, max_frames=last + 1)
    carried = [row for row in seen if row[0] in ("lift_cup", "bring_to_mouth", "swallow")]
    assert carried
    # The prosthesis's wrist is supinated all the while, the user's arm turned against it.
    assert all(row[4] > 1.0 for row in carried)
    assert max(abs(row[4] + row[5]) for row in carried) < 0.1
    assert max(row[3] for row in carried) < 30.0  # on main: 55-70 degrees
    # Put down on its base, not on its side (on main: about 90 degrees, lying). It does not
    # yet stand flat in every episode: here it leans 20 degrees on its rim at the end.
    sub, supported, height, tilt, _, _ = seen[-1]
    assert sub == "place_cup"
    assert supported and height < 0.02 and tilt < 30.0, (height, tilt)


def test_only_the_mug_is_kept_level(env, profile):
    # The brush is not carried level: its brush_right supination turns the hand, and the
    # user's arm stays as it was.
    plan = habitual_plan(profile, "brush_teeth")
    first = plan.subtasks.index("brush_right")
    rows = []

    def on_frame(i, loop, decision, truth):
        rows.append((loop.forearm_roll_target_rad, loop.arm_turn_rad))

    run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=0,
                on_frame=on_frame, max_frames=first + 20)
    roll, turn = rows[-1]
    assert roll > 1.0 and abs(turn) < 0.1


def test_the_mug_stays_upright_while_level_cup_pronates_the_wrist(env, profile):
    # level_cup turns the prosthesis's roll from +1.2 to -1.2 rad with the mug in the hook.
    # The loaded roll lags its commanded ramp by up to a second; an arm turn that followed
    # the commanded roll a frame behind tipped the mug 55-60 degrees there (twin trial 0,
    # seed 0) and twisted it in the hook. The arm now holds the hand's roll at every step.
    plan = habitual_plan(profile, "drink_from_cup")
    rows = []

    def on_frame(i, loop, decision, truth):
        if truth.subtask == "level_cup":
            rows.append((float(np.degrees(loop.object_tilt_rad)), loop.forearm_roll_rad,
                         loop.arm_turn_rad, bool(loop.object_in_hand)))

    last = max(i for i, s in enumerate(plan.subtasks) if s == "level_cup")
    run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=0,
                on_frame=on_frame, max_frames=last + 1)
    assert rows and all(row[3] for row in rows)
    assert rows[-1][1] < -1.0  # the wrist did pronate
    assert max(abs(row[1] + row[2]) for row in rows) < 0.1  # the hand's roll stayed
    assert max(row[0] for row in rows) < 20.0, max(row[0] for row in rows)


def test_hold_hand_roll_keeps_the_hand_against_the_prosthesis_roll():
    # The bare environment: the hand's roll in space (roll + arm turn) stays at the held
    # value while the prosthesis supinates; a turn of the arm's own ends the hold.
    from shared_control.sim._env import ShadowHandADLEnv

    bare = ShadowHandADLEnv()
    try:
        bare.reset(seed=0, options={"adl": "drink_from_cup"})
        bare.hold_hand_roll(0.0, duration_s=0.0)
        assert bare.holding_hand_roll
        nets = []
        for _ in range(60):
            bare.actuate("wrist_supinate")
            nets.append(bare.forearm_roll_rad + bare.arm_turn_rad)
        assert bare.forearm_roll_rad > 1.0
        assert max(abs(n) for n in nets) < 0.05, max(abs(n) for n in nets)
        bare.turn_arm(0.0, duration_s=0.0)
        assert not bare.holding_hand_roll
        bare.actuate("hold", 20)
        assert abs(bare.arm_turn_rad) < 0.1  # the arm turned back: it no longer holds the roll
        with pytest.raises(ValueError):
            bare.hold_hand_roll(float("nan"))
    finally:
        bare.close()
