"""Robust sensor ranges (issue 32, item 4): one bad training sample must not switch off the
plausibility checks, and no training data widens a physical limit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from shared_control.control import SharedController, replay
from shared_control.control._sensors import (
    ACC_LIMIT_G,
    ACC_MAX_G,
    EMG_MAX_MV,
    SensorCheck,
    SensorRanges,
)
from shared_control.data import Dataset, Trial

TINY_DIM, TINY_KERNELS = 1024, 168  # as tests/conftest.py

_FIELDS = ("subject", "adl", "trial", "emg", "acc", "subtask", "segment", "force_state",
           "last_rep", "frame_rate_hz")


def _trial(t, **change):
    """A copy of trial ``t`` with some fields replaced."""
    kw = {k: getattr(t, k) for k in _FIELDS}
    kw.update(change)
    return Trial(**kw)


def _spiked(t, frame, field, value):
    x = np.array(getattr(t, field), dtype=np.float64)
    x[frame] = value
    return _trial(t, **{field: x})


@pytest.fixture(scope="module")
def train(tiny_twin):
    return list(tiny_twin.select(trials=[0, 1]).trials)


@pytest.fixture(scope="module")
def held_out(tiny_twin):
    return tiny_twin.select(trials=[2], adl="open_jar").trials[0]


@pytest.fixture(scope="module")
def spiked_controller(tiny_profile, tiny_twin, train):
    """Fitted as ``tiny_controller``, with EMG 1e6 in frame 7 of the first training trial and
    acc 1e30 in frame 11 of the second."""
    bad = [_spiked(train[0], 7, "emg", 1e6), _spiked(train[1], 11, "acc", 1e30), *train[2:]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl = SharedController(tiny_profile, dim=TINY_DIM, n_kernels=TINY_KERNELS,
                                random_state=0).fit(Dataset(bad, profile=tiny_profile))
    return ctrl, [str(w.message) for w in caught if issubclass(w.category, UserWarning)], bad


def _head(t, n=400, **change):
    """The first ``n`` frames of trial ``t`` (a short stream keeps the test fast)."""
    kw = {k: getattr(t, k) for k in _FIELDS}
    kw = {k: (v[:n] if isinstance(v, np.ndarray) else v) for k, v in kw.items()}
    kw.update({k: v[:n] for k, v in change.items()})
    return Trial(**kw)


def _flagged(ctrl, trial, reason):
    return np.mean([reason in d.reasons for d in replay(ctrl, trial)])


def test_one_spiked_sample_does_not_widen_the_fitted_ranges(train):
    clean = SensorRanges.of(train)
    for field, value, frame in (("emg", 1e6, 7), ("emg", 1e308, 3), ("acc", 1e30, 11),
                                ("emg", -1.0, 5), ("acc", -20.0, 0)):
        bad = [_spiked(train[0], frame, field, value), *train[1:]]
        with pytest.warns(UserWarning, match=rf"trial {train[0].id}: 1 implausible .* "
                                             rf"frame {frame}\b"):
            got = SensorRanges.of(bad)
        for name in ("emg_max", "acc_abs_max", "acc_step_max", "emg_rest_level"):
            assert getattr(got, name) == pytest.approx(getattr(clean, name), rel=0.05), (
                field, value, name)


def test_a_few_large_but_physical_samples_do_not_widen_the_emg_range(train):
    # 3 frames at 9 mV (inside the amplifier range, so not dropped): the quantile ignores them
    clean = SensorRanges.of(train)
    emg = np.array(train[0].emg, dtype=np.float64)
    emg[[10, 50, 90]] = 9.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing to drop, nothing to warn
        got = SensorRanges.of([_trial(train[0], emg=emg), *train[1:]])
    assert got.emg_max == pytest.approx(clean.emg_max, rel=0.1)
    assert got.emg_max < 2 * float(np.max([t.emg for t in train[:1]]))


def test_clean_ranges_keep_the_training_span(train):
    r = SensorRanges.of(train)
    emg = max(float(np.max(t.emg)) for t in train)
    acc = max(float(np.max(np.abs(t.acc))) for t in train)
    # the fitted values stay of the order of the raw maxima (margin 1.5 on the 99.9th pct)
    assert 0.7 * emg <= r.emg_max <= 2.0 * emg
    assert 0.7 * acc <= r.acc_abs_max <= 2.0 * acc
    assert r.to_list() == [r.emg_max, r.acc_abs_max, r.acc_step_max, r.emg_rest_level]


def test_training_data_never_widen_a_physical_limit():
    # an old model whose ranges are far beyond the physical bounds
    run = SensorCheck().start(SensorRanges(emg_max=1e6, acc_abs_max=1e6, acc_step_max=1.0))
    assert run.emg(np.full(4, EMG_MAX_MV * 1.01)) == "implausible_emg"
    assert run.emg(np.full(4, EMG_MAX_MV * 0.5)) == ""
    assert run.acc(np.array([0.0, 0.0, ACC_MAX_G * 1.01])) == "implausible_acc"
    # the floor stays: up to ACC_LIMIT_G is always plausible
    low = SensorCheck().start(SensorRanges(emg_max=0.1, acc_abs_max=0.01, acc_step_max=1.0))
    assert low.acc(np.array([0.0, 0.0, ACC_LIMIT_G])) == ""


def test_a_spiked_training_set_fits_warns_and_keeps_the_checks(
        spiked_controller, tiny_controller, held_out):
    ctrl, messages, bad = spiked_controller
    assert any(f"trial {bad[0].id}:" in m and "frame 7" in m for m in messages), messages
    assert any(f"trial {bad[1].id}:" in m and "frame 11" in m for m in messages), messages
    loud = _head(held_out, emg=np.asarray(held_out.emg) * 100.0)
    # as with the clean model: 100x EMG is implausible on (nearly) every frame
    assert _flagged(tiny_controller, loud, "implausible_emg") >= 0.95
    assert _flagged(ctrl, loud, "implausible_emg") >= 0.95
    # below the physical bound only the fitted range decides: as the clean model's
    for scale in (10.0, 20.0):
        x = _head(held_out, emg=np.asarray(held_out.emg) * scale)
        assert _flagged(ctrl, x, "implausible_emg") == pytest.approx(
            _flagged(tiny_controller, x, "implausible_emg"), abs=0.05), scale
    # acc at 10 g (beyond the floor) is flagged
    hard = _head(held_out, acc=np.asarray(held_out.acc) + np.array([0.0, 0.0, 10.0]))
    assert _flagged(ctrl, hard, "implausible_acc") >= 0.95


def test_a_held_out_twin_trial_is_not_flagged(spiked_controller, tiny_controller, held_out):
    for ctrl in (tiny_controller, spiked_controller[0]):
        for reason in ("implausible_emg", "implausible_acc"):
            assert _flagged(ctrl, held_out, reason) == 0.0, reason


def test_robust_ranges_survive_save_and_load(spiked_controller, tmp_path):
    ctrl = spiked_controller[0]
    ctrl.save(tmp_path / "m")
    back = SharedController.load(tmp_path / "m")
    assert back.layers_.sensor_ranges() == ctrl.layers_.sensor_ranges()
