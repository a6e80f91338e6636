"""EMGSubtaskClassifier: the current sub-task from the last EMG frames."""

from __future__ import annotations

import numpy as np
import pytest

from shared_control.errors import ModelFormatError
from shared_control.recognition import EMGSubtaskClassifier


def _windows(n_per_class=40, n_classes=3, n_ch=6, frames=12, seed=0):
    # Each class activates its own pair of channels; MAV is positive with multiplicative noise.
    rng = np.random.default_rng(seed)
    X, y = [], []
    for c in range(n_classes):
        base = np.full(n_ch, 0.02)
        base[2 * c % n_ch:(2 * c % n_ch) + 2] = 0.2
        X.append(base[None, :, None] * rng.lognormal(0.0, 0.4, (n_per_class, n_ch, frames)))
        y += [f"s{c}"] * n_per_class
    return np.concatenate(X), np.array(y)


def test_fit_predict_separates_muscle_patterns_and_uses_only_the_last_frames():
    X, y = _windows()
    clf = EMGSubtaskClassifier(frames=5).fit(X, y)
    assert list(clf.classes_) == ["s0", "s1", "s2"]
    Xt, yt = _windows(seed=1)
    assert np.mean(clf.predict(Xt) == yt) > 0.95
    p = clf.predict_proba(Xt)
    assert p.shape == (len(yt), 3) and np.allclose(p.sum(axis=1), 1.0)
    # Frames before the last 5 do not matter.
    Xm = Xt.copy()
    Xm[:, :, :-5] = 7.0
    assert np.array_equal(clf.predict_proba(Xm), p)


def test_binary_keeps_two_columns_in_class_order():
    X, y = _windows(n_classes=2)
    clf = EMGSubtaskClassifier(frames=4).fit(X, y)
    p = clf.predict_proba(X)
    assert p.shape == (X.shape[0], 2)
    assert np.mean(clf.classes_[p.argmax(axis=1)] == y) > 0.95


def test_state_round_trip_and_checks():
    X, y = _windows()
    clf = EMGSubtaskClassifier(frames=6, floor=1e-3).fit(X, y)
    meta, arrays = clf.to_state()
    back = EMGSubtaskClassifier.from_state(meta, arrays)
    assert back.frames == 6 and back.floor == 1e-3
    assert np.array_equal(back.predict_proba(X), clf.predict_proba(X))
    bad = dict(arrays, coef=arrays["coef"][:2])
    with pytest.raises(ModelFormatError, match="coef"):
        EMGSubtaskClassifier.from_state(meta, bad)
    bad = dict(arrays, priors=np.array([0.5, 0.5, 0.0]))
    with pytest.raises(ModelFormatError, match="priors"):
        EMGSubtaskClassifier.from_state(meta, bad)
    with pytest.raises(ModelFormatError, match="frames"):
        EMGSubtaskClassifier.from_state(dict(meta, frames=0), arrays)


@pytest.mark.parametrize("params, match", [({"frames": 0}, "frames"),
                                           ({"frames": 2.5}, "frames"),
                                           ({"floor": 0.0}, "floor")])
def test_bad_parameters(params, match):
    X, y = _windows()
    with pytest.raises(ValueError, match=match):
        EMGSubtaskClassifier(**params).fit(X, y)


def test_bad_inputs():
    X, y = _windows()
    with pytest.raises(ValueError, match="two"):
        EMGSubtaskClassifier().fit(X, np.full(len(y), "s0"))
    with pytest.raises(ValueError, match="labels"):
        EMGSubtaskClassifier().fit(X, y[:-1])
    clf = EMGSubtaskClassifier(frames=5).fit(X, y)
    with pytest.raises(ValueError):
        clf.predict_proba(X[:, :3])  # wrong channel count
    with pytest.raises(ValueError):
        clf.predict_proba(X[:, :, :3])  # shorter than frames
