"""Rest between activities: the rest actuation, and the next activity from empty windows."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from shared_control.control import RestWatch, SharedController, replay

_FIELDS = ("actuation", "safe", "reason", "adl", "subtask", "recalled_actuation")


def _quiet(trial, n, scale=0.2):
    """``n`` frames of a nearly silent arm at rest: the trial's first frames, scaled down,
    with a live sensor's noise (frame-to-frame MAV fluctuation; a bit-identical
    accelerometer would be a frozen one)."""
    rng = np.random.default_rng(0)
    emg = np.tile(trial.emg[:1] * scale, (n, 1))
    emg = emg * np.exp(0.15 * rng.standard_normal(emg.shape))
    acc = np.tile(trial.acc[:1], (n, 1)) + 0.005 * rng.standard_normal((n, 3))
    return emg, acc


def _with(ctrl, **rest):
    """The fitted controller with another rest watch (the same layers)."""
    params = clone(ctrl).set_params(rest_watch=RestWatch(**rest)).get_params(deep=False)
    params.pop("profile")
    return SharedController.from_layers(ctrl.profile, ctrl.layers_, **params)


def test_the_activity_after_a_rest_decides_as_from_a_reset(tiny_controller, tiny_twin):
    ctrl = _with(tiny_controller, exit_frames=1)
    trial = tiny_twin.select(trials=[2], adl="open_jar").trials[0]
    first = tiny_twin.select(trials=[2], adl="drink_from_cup").trials[0]
    rest_emg, rest_acc = _quiet(trial, 60)
    run = ctrl.session()
    before = [run.step(e, a, str(f)) for e, a, f in
              zip(first.emg, first.acc, first.force_state, strict=True)]
    at_rest = [run.step(e, a, "no_contact") for e, a in zip(rest_emg, rest_acc, strict=True)]
    after = [run.step(e, a, str(f)) for e, a, f in
             zip(trial.emg, trial.acc, trial.force_state, strict=True)]
    assert not any(d.resting for d in before)
    # resting by the enter_frames-th quiet frame (sooner when the activity ended quietly),
    # with the profile's rest actuation
    k = RestWatch().enter_frames
    assert all(d.resting and not d.safe and d.adl is None for d in at_rest[k:])
    assert {d.actuation for d in at_rest[k:]} == {ctrl.profile.rest_actuation}
    fresh = list(replay(ctrl, trial))
    got = [tuple(getattr(d, f) for f in _FIELDS) for d in after]
    want = [tuple(getattr(d, f) for f in _FIELDS) for d in fresh]
    assert got == want


def test_no_rest_with_an_object_in_the_hand_or_when_switched_off(tiny_controller, tiny_twin):
    trial = tiny_twin.trials[0]
    emg, acc = _quiet(trial, 60)
    held = tiny_controller.session()
    assert not any(held.step(e, a, "gripping").resting for e, a in zip(emg, acc, strict=True))
    off = _with(tiny_controller, level_ratio=0.0).session()
    assert not any(off.step(e, a, "no_contact").resting for e, a in zip(emg, acc, strict=True))
    on = tiny_controller.session()
    assert any(on.step(e, a, "no_contact").resting for e, a in zip(emg, acc, strict=True))


def test_activity_frames_of_the_twin_rarely_look_like_rest(tiny_controller, tiny_twin):
    # held-out trial: the fitted level sits below the user's activity
    trial = tiny_twin.select(trials=[2]).trials[0]
    resting = [d.resting for d in replay(tiny_controller, trial)]
    assert np.mean(resting) < 0.01


def test_the_rest_level_is_saved_with_the_model(tiny_controller, tiny_twin, tmp_path):
    tiny_controller.save(tmp_path / "m")
    back = SharedController.load(tmp_path / "m")
    level = tiny_controller.layers_.sensor_ranges().emg_rest_level
    assert level is not None and level > 0
    assert back.layers_.sensor_ranges().emg_rest_level == pytest.approx(level)
    assert back.rest_watch_.get_params() == tiny_controller.rest_watch_.get_params()
    trial = tiny_twin.trials[0]
    emg, acc = _quiet(trial, 30)
    a, b = tiny_controller.session(), back.session()
    for e, x in zip(emg, acc, strict=True):
        assert a.step(e, x, "no_contact").resting == b.step(e, x, "no_contact").resting


@pytest.mark.parametrize("kw", [{"level_ratio": 1.5}, {"level_ratio": -0.1},
                                {"enter_frames": 0}, {"exit_frames": 2.5}])
def test_bad_parameters_are_named(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        RestWatch(**kw).check()


def test_a_faulty_frame_at_rest_gets_the_fail_safe_and_the_rest_goes_on(tiny_controller,
                                                                        tiny_twin):
    trial = tiny_twin.trials[0]
    emg, acc = _quiet(trial, 40)
    run = tiny_controller.session()
    out = [run.step(e, a, "no_contact") for e, a in zip(emg[:20], acc[:20], strict=True)]
    assert out[-1].resting
    bad = run.step(np.full_like(emg[0], np.nan), acc[0], "no_contact")
    assert bad.safe and "nan_emg" in bad.reasons and not bad.resting
    assert bad.actuation == tiny_controller.profile.safe_actuation
    after = [run.step(e, a, "no_contact") for e, a in zip(emg[20:], acc[20:], strict=True)]
    assert all(d.resting for d in after)
