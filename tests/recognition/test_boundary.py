"""BoundaryDetector and boundary_features: is a new sub-task beginning?"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from sklearn.ensemble import GradientBoostingClassifier
from sklearn.metrics import roc_auc_score
from sklearn.utils import check_random_state

from shared_control.errors import ModelFormatError
from shared_control.recognition import (
    BOUNDARY_FEATURE_FRAMES,
    BoundaryDetector,
    boundary_features,
)

N_EMG = 8
FRAMES = BOUNDARY_FEATURE_FRAMES + 4  # a few older frames, which must not matter
RECENT = 6  # a boundary within the last 6 frames is a positive window


def _stream(rng, n_frames=150, n_emg=N_EMG):
    """One recording: accelerometer, EMG MAV and force code, and the frames where sub-tasks
    begin. Each sub-task moves the hand to a new posture (a step or a 3-frame ramp), changes
    the muscle pattern and sometimes the force state; jolts inside sub-tasks are distractors."""
    starts = [int(rng.integers(8, 20))]
    while starts[-1] < n_frames:
        starts.append(starts[-1] + int(rng.integers(15, 35)))
    acc_level, emg_level, code = rng.normal(0, 0.5, 3), rng.normal(-2, 0.5, n_emg), 0
    acc = np.empty((3, n_frames))
    log_emg = np.empty((n_emg, n_frames))
    force = np.empty(n_frames)
    seg = np.searchsorted(starts, np.arange(n_frames), side="right")
    prev_acc = acc_level
    for f in range(n_frames):
        if f in starts:
            prev_acc = acc_level
            acc_level = acc_level + rng.normal(0, 0.35, 3)
            emg_level = emg_level + rng.normal(0, 0.5, n_emg)
            code = code if rng.random() < 0.4 else int(rng.integers(0, 4))
        ramp = min(1.0, (f - starts[seg[f] - 1] + 1) / 3) if seg[f] > 0 and seg[f] % 2 else 1.0
        acc[:, f] = prev_acc + ramp * (acc_level - prev_acc)
        log_emg[:, f] = emg_level
        force[f] = code
    acc += np.cumsum(rng.normal(0, 0.01, acc.shape), axis=1) + rng.normal(0, 0.03, acc.shape)
    jolts = rng.random(n_frames) < 0.04
    acc[:, jolts] += rng.normal(0, 0.25, (3, int(jolts.sum())))
    emg = np.exp(log_emg + rng.normal(0, 0.3, log_emg.shape))
    return np.vstack([acc, emg, force[None]]), np.array(starts)


def _windows(n_streams, seed, n_emg=N_EMG):
    rng = np.random.default_rng(seed)
    X, y, group = [], [], []
    for k in range(n_streams):
        s, starts = _stream(rng, n_emg=n_emg)
        for end in range(FRAMES - 1, s.shape[1], 2):
            X.append(s[:, end - FRAMES + 1:end + 1])
            y.append(bool(np.any((starts > end - RECENT) & (starts <= end))))
            group.append(k)
    return np.array(X), np.array(y), np.array(group)


@pytest.fixture(scope="module")
def data():
    return _windows(40, seed=0)


@pytest.fixture(scope="module")
def fitted(data):
    X, y, g = data
    train = g < 30
    return BoundaryDetector(random_state=0).fit(X[train], y[train])


def _window(n_emg=4, frames=BOUNDARY_FEATURE_FRAMES):
    w = np.zeros((3 + n_emg + 1, frames))
    w[3:3 + n_emg] = 1.0  # log 1 = 0
    return w


# ---------------------------------------------------------------------------------- features
def test_features_of_hand_made_windows():
    F = boundary_features(np.stack([_window(), _window() + 0.5]))
    assert F.shape == (2, 18) and F.dtype == np.float64
    np.testing.assert_allclose(F, 0.0, atol=1e-12)  # nothing changes, nothing to see

    w = _window()
    w[-1, -2:] = 1.0  # the force state changes at frame -2
    expected = np.zeros(18)
    expected[8:10] = [1 / 3, 1 / 8]
    np.testing.assert_allclose(boundary_features(w[None])[0], expected, atol=1e-12)

    w = _window()
    w[0, -3:] = 1.0  # the hand moves 1 g along x for the last 3 frames ...
    w[3, -3:] = np.exp(2.0)  # ... while the first of 4 EMG channels rises by e^2
    expected = np.zeros(18)
    expected[0:4] = [0, 1 / 4, 1 / 8, 0]  # one jerk of 1 at frame -3
    expected[4:6] = [1.0, 0.5]  # last 3 / last 6 frames against [-20, -8)
    expected[6:8] = [2 / 2, 1 / 2]  # |(2, 0, 0, 0)| / sqrt(4), then half of it
    expected[[10, 13]] = 1.0
    expected[16:18] = [0.5, 0.5]
    np.testing.assert_allclose(boundary_features(w[None])[0], expected, atol=1e-12)


def test_features_read_the_last_30_frames_and_floor_the_emg(data):
    X, _, _ = data
    F = boundary_features(X[:50])
    old = X[:50].copy()
    old[:, :, :-BOUNDARY_FEATURE_FRAMES] = 123.0
    np.testing.assert_array_equal(boundary_features(old), F)
    np.testing.assert_allclose(boundary_features(X[:50, :, -BOUNDARY_FEATURE_FRAMES:]), F,
                               rtol=1e-12, atol=1e-12)
    # one window at a time gives the rows of the batch
    np.testing.assert_allclose(np.vstack([boundary_features(x[None]) for x in X[:5]]), F[:5],
                               rtol=1e-12, atol=1e-12)
    # zero and negative MAV are floored at 1e-4 before the logarithm
    w = _window()
    w[3, -3:] = 0.0
    w[3, :-3] = -5.0
    assert np.all(np.isfinite(boundary_features(w[None])))


# ----------------------------------------------------------------------------------- fitting
def test_detects_boundaries_on_held_out_streams(fitted, data):
    X, y, g = data
    test = g >= 30
    p = fitted.predict_proba(X[test])
    assert p.shape == (int(test.sum()), 2)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert roc_auc_score(y[test], p[:, 1]) > 0.8
    assert fitted.predict(X[test]).dtype == bool
    assert 0.0 < fitted.prior_ < 0.5
    np.testing.assert_array_equal(fitted.classes_, [False, True])
    assert fitted.n_emg_channels_ == N_EMG


def test_equals_sklearn_gradient_boosting(fitted, data):
    X, y, g = data
    train = g < 30
    seed = check_random_state(0).randint(np.iinfo(np.int32).max)
    ref = GradientBoostingClassifier(loss="log_loss", n_estimators=100, max_depth=3,
                                     learning_rate=0.1, subsample=0.8, random_state=seed)
    ref.fit(boundary_features(X[train]), y[train])
    F = boundary_features(X)
    np.testing.assert_allclose(fitted.predict_proba(X), ref.predict_proba(F), rtol=0, atol=1e-10)
    np.testing.assert_allclose(fitted.decision_function(X), ref.decision_function(F),
                               rtol=0, atol=1e-10)
    n_trees, max_nodes = fitted.feature_.shape
    assert n_trees == 100 and max_nodes <= 15
    for name in ("feature_", "left_", "right_"):
        assert getattr(fitted, name).dtype == np.intp
    assert np.all((fitted.feature_ == -1) == (fitted.left_ == -1))


def test_boundary_proba_is_predict_proba_of_one_window(fitted, data):
    X, _, _ = data
    batch = fitted.predict_proba(X[:40])[:, 1]
    for k in range(40):
        p = fitted.boundary_proba(X[k])
        assert isinstance(p, float)
        assert p == fitted.predict_proba(X[k][None])[0, 1]
        assert p == pytest.approx(batch[k], abs=1e-12)


def test_bool_and_integer_labels_fit_the_same_trees(data):
    X, y, _ = data
    a = BoundaryDetector(n_estimators=10, random_state=3).fit(X[:300], y[:300])
    b = BoundaryDetector(n_estimators=10, random_state=3).fit(X[:300], y[:300].astype(int))
    np.testing.assert_array_equal(a.predict_proba(X[:300]), b.predict_proba(X[:300]))


def test_random_state_reproduces_the_trees(data):
    X, y, _ = data
    kw = {"n_estimators": 15, "subsample": 0.5}
    a = BoundaryDetector(random_state=7, **kw).fit(X[:400], y[:400])
    b = BoundaryDetector(random_state=7, **kw).fit(X[:400], y[:400])
    c = BoundaryDetector(random_state=8, **kw).fit(X[:400], y[:400])
    for name in ("feature_", "threshold_", "left_", "right_", "value_"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.init_ == b.init_
    assert not np.array_equal(a.value_, c.value_)


# ------------------------------------------------------------------------------- persistence
def test_state_round_trip_through_npz(fitted, data, tmp_path):
    X, _, _ = data
    meta, arrays = fitted.to_state()
    assert meta["type"] == "BoundaryDetector" and meta["version"] == 1
    for name in ("feature", "left", "right"):
        assert arrays[name].dtype == np.int64
    path = tmp_path / "boundary.npz"
    np.savez(path, **arrays)
    with np.load(path, allow_pickle=False) as f:
        loaded = {k: f[k] for k in f.files}
    back = BoundaryDetector.from_state(json.loads(json.dumps(meta)), loaded)
    np.testing.assert_array_equal(back.predict_proba(X), fitted.predict_proba(X))
    assert back.boundary_proba(X[3]) == fitted.boundary_proba(X[3])
    assert back.get_params() == fitted.get_params()


def _backwards(arrays):
    left = arrays["left"].copy()
    t, k = np.argwhere(left > 0)[-1]  # an inner node that is not a root
    left[t, k] = k
    return {**arrays, "left": left}


def _one_child(arrays):
    right = arrays["right"].copy()
    right[0, 0] = -1
    return {**arrays, "right": right}


@pytest.mark.parametrize("change, words", [
    (lambda m, a: ({**m, "type": "EMGSubtaskClassifier"}, a), "type"),
    (lambda m, a: ({**m, "version": 2}, a), "version"),
    (lambda m, a: ({k: v for k, v in m.items() if k != "init"}, a), "init"),
    (lambda m, a: ({**m, "extra": 1}, a), "extra"),
    (lambda m, a: ({**m, "prior": 1.0}, a), "prior"),
    (lambda m, a: ({**m, "n_estimators": 99}, a), "feature"),
    (lambda m, a: ({**m, "max_depth": 2}, a), "max_depth"),
    (lambda m, a: ({**m, "n_emg_channels": 0}, a), "n_emg_channels"),
    (lambda m, a: (m, {k: v for k, v in a.items() if k != "value"}), "value"),
    (lambda m, a: (m, {**a, "threshold": a["threshold"][:, :-1]}), "threshold"),
    (lambda m, a: (m, {**a, "value": a["value"][:-1]}), "value"),
    (lambda m, a: (m, {**a, "value": np.where(a["value"] == a["value"].max(), np.nan,
                                              a["value"])}), "value"),
    (lambda m, a: (m, {**a, "feature": np.where(a["feature"] == 0, 18, a["feature"])}),
     "feature"),
    (lambda m, a: (m, {**a, "feature": a["feature"].astype(np.float64)}), "feature"),
    (lambda m, a: (m, {**a, "right": a["right"] + 100}), "right"),
    (lambda m, a: (m, _backwards(a)), "left"),
    (lambda m, a: (m, _one_child(a)), "right"),
])
def test_from_state_names_what_is_wrong(fitted, change, words):
    meta, arrays = fitted.to_state()
    meta, arrays = change(copy.deepcopy(meta), {k: v.copy() for k, v in arrays.items()})
    with pytest.raises(ModelFormatError, match=words):
        BoundaryDetector.from_state(meta, arrays)


def test_to_state_refuses_parameters_changed_after_fit(data):
    X, y, _ = data
    det = BoundaryDetector(n_estimators=5, random_state=0).fit(X[:200], y[:200])
    det.set_params(n_estimators=6)
    with pytest.raises(ValueError, match="refit"):
        det.to_state()


# ------------------------------------------------------------------------------- bad inputs
def test_bad_windows(fitted, data):
    X, y, _ = data
    with pytest.raises(ValueError, match="3-D"):
        boundary_features(X[0])
    with pytest.raises(ValueError, match="at least 30"):
        fitted.predict_proba(X[:, :, -29:])
    with pytest.raises(ValueError, match="fitted with 12"):
        fitted.predict_proba(X[:, :-1])
    bad = X[:5].copy()
    bad[2, 4, -1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fitted.predict(bad)
    with pytest.raises(ValueError, match="EMG"):
        BoundaryDetector().fit(X[:, [0, 1, 2, -1]], y)
    with pytest.raises(ValueError, match="hold numbers"):
        boundary_features(np.full((2, 6, 30), "a"))


@pytest.mark.parametrize("labels, match", [
    (lambda y: np.where(y, "start", "go"), "binary"),
    (lambda y: y.astype(int) * 2, "binary"),
    (lambda y: y[:-1], "1-D"),
    (lambda y: y[:, None], "1-D"),
    (lambda y: np.zeros_like(y), "one class"),
    (lambda y: np.ones(len(y), dtype=bool), "one class"),
])
def test_bad_labels(data, labels, match):
    X, y, _ = data
    with pytest.raises(ValueError, match=match):
        BoundaryDetector(n_estimators=2).fit(X[:100], labels(y[:100]))


@pytest.mark.parametrize("params, match", [
    ({"n_estimators": 0}, "n_estimators"), ({"n_estimators": 2.5}, "n_estimators"),
    ({"n_estimators": True}, "n_estimators"), ({"max_depth": 0}, "max_depth"),
    ({"max_depth": 11}, "max_depth"), ({"learning_rate": 0.0}, "learning_rate"),
    ({"learning_rate": 1.5}, "learning_rate"), ({"learning_rate": "0.1"}, "learning_rate"),
    ({"subsample": 0.0}, "subsample"), ({"subsample": 1.01}, "subsample"),
])
def test_bad_parameters(data, params, match):
    X, y, _ = data
    with pytest.raises(ValueError, match=match):
        BoundaryDetector(**params).fit(X[:100], y[:100])
