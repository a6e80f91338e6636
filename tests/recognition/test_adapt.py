"""adapt(): recalibration from a few windows of a new session (range, electrode shift, weight)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from recognition_data import DIM, adl_dataset

from shared_control import hdc
from shared_control.data import Dataset, Trial
from shared_control.errors import UnknownLabelError
from shared_control.recognition import ADLRecognizer, HDCClassifier

GRID = np.arange(16).reshape(4, 4)  # channel r * 4 + c at row r, column c


def _session(seed, n=90, t=6, gain=1.0, shift=(0, 0)):
    """Three classes, each a smooth blob of activity on the 4 x 4 grid at its own place.

    ``shift`` moves the array: the channel at (r, c) reads what (r - dr, c - dc) read before.
    """
    rng = np.random.default_rng(seed)
    centres = [(0.5, 0.5), (2.5, 1.0), (1.5, 3.0)]
    rr, cc = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    maps = np.stack([np.exp(-((rr - a) ** 2 + (cc - b) ** 2) / 1.5) for a, b in centres])
    y = np.arange(n) % 3
    X = maps[y][:, :, :, None] * rng.uniform(0.6, 1.0, (n, 1, 1, t))
    X = X + 0.05 * rng.random(X.shape)
    dr, dc = shift
    X = np.roll(X, (dr, dc), axis=(1, 2))  # position (r, c) now holds (r - dr, c - dc)
    return gain * X.reshape(n, 16, t), np.array(["a", "b", "c"])[y]


@pytest.fixture(scope="module")
def fitted():
    X, y = _session(0)
    return HDCClassifier(dim=DIM, ngram=2, random_state=0).fit(X, y)


def test_adapt_recovers_gain_and_electrode_shift(fitted):
    Xn, yn = _session(1, gain=3.0, shift=(1, -1))
    Xt, yt = _session(2, gain=3.0, shift=(1, -1))
    assert fitted.score(Xt, yt) < 0.8  # the old model fails on the moved, louder array
    m = copy.deepcopy(fitted)
    m.adapt(Xn[:9], yn[:9], grid=GRID, max_shift=(1, 1), weight=0.2)
    assert m.shift_ == (1, -1)
    assert m.score(Xt, yt) > 0.95
    # without the grid no shift is searched
    m2 = copy.deepcopy(fitted).adapt(Xn[:9], yn[:9], weight=0.2)
    assert m2.shift_ == (0, 0)


def test_adapt_without_drift_keeps_the_model(fitted):
    X, y = _session(3)
    m = copy.deepcopy(fitted).adapt(X[:9], y[:9], grid=GRID, renormalize=False)
    assert m.shift_ == (0, 0)
    np.testing.assert_array_equal(m.channel_vectors_, fitted.channel_vectors_)
    assert m.score(*_session(4)) > 0.95


def test_weight_one_replaces_the_prototypes(fitted):
    X, y = _session(5, gain=2.0)
    m = copy.deepcopy(fitted).adapt(X, y, weight=1.0, renormalize=False)
    v = m.encode(X)
    got = hdc.unpack(m.memory_.prototypes, DIM).astype(bool)
    for k, c in enumerate(m.classes_):
        count = hdc.unpack(v[y == c], DIM).sum(axis=0)
        n = int(np.sum(y == c))
        decided = 2 * count != n  # exact ties may go either way
        np.testing.assert_array_equal(got[k][decided], (2 * count > n)[decided])
    assert list(m.n_examples_) == [int(n) + int(np.sum(y == c)) for n, c in
                                   zip(fitted.n_examples_, fitted.classes_, strict=True)]
    # weight=None bundles like partial_fit
    a = copy.deepcopy(fitted).adapt(X, y, weight=None, renormalize=False)
    b = copy.deepcopy(fitted).partial_fit(X, y)
    np.testing.assert_array_equal(a.memory_.prototypes, b.memory_.prototypes)


def test_adapt_round_trips(fitted):
    X, y = _session(6, gain=2.0, shift=(0, 1))
    m = copy.deepcopy(fitted).adapt(X[:9], y[:9], grid=GRID)
    back = HDCClassifier.from_state(*m.to_state())
    np.testing.assert_array_equal(back.predict_proba(X), m.predict_proba(X))


def test_adapt_bad_input(fitted):
    X, y = _session(7)
    m = copy.deepcopy(fitted)
    with pytest.raises(ValueError, match="channels"):
        m.adapt(X[:, :15], y)
    with pytest.raises(UnknownLabelError, match="zzz"):
        m.adapt(X[:3], np.array(["a", "b", "zzz"]))
    with pytest.raises(ValueError, match="no cases"):
        m.adapt(X[:0], y[:0])
    with pytest.raises(ValueError, match="weight"):
        m.adapt(X, y, weight=0.0)
    with pytest.raises(ValueError, match="grid"):
        m.adapt(X, y, grid=[[0, 1], [1, 2]])
    with pytest.raises(ValueError, match="grid"):
        m.adapt(X, y, grid=[[0, 99]])
    bad = X.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        m.adapt(bad, y)
    # nothing changed on the way
    np.testing.assert_array_equal(m.memory_.prototypes, fitted.memory_.prototypes)
    np.testing.assert_array_equal(m.channel_low_, fitted.channel_low_)
    with pytest.raises(Exception, match="fit"):
        HDCClassifier(dim=DIM).adapt(X, y)


# ------------------------------------------------------------------------------ ADLRecognizer
def _moved(trial: Trial, gain: float, roll: int) -> Trial:
    # The array turned by ``roll`` columns of the default 4-row grid (12 channels: 4 x 3),
    # and every channel ``gain`` times louder.
    emg = trial.emg.reshape(trial.n_frames, 3, 4)  # channel k = column k // 4, row k % 4
    emg = gain * np.roll(emg, roll, axis=1).reshape(trial.n_frames, 12)
    return Trial(trial.subject, trial.adl, trial.trial, emg, trial.acc, trial.subtask,
                 trial.segment, trial.force_state, trial.last_rep)


@pytest.fixture(scope="module")
def rec():
    return ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3,
                         indicator_frames=10, random_state=0).fit(adl_dataset().exclude(trials=3))


def test_adl_adapt_recovers_a_turned_array(rec):
    data = adl_dataset()
    new = [_moved(t, 2.5, 1) for t in data.select(trials=0).trials]
    test = [_moved(t, 2.5, 1) for t in data.select(trials=3).trials]

    def acc(r):
        return np.mean([np.mean(r.predict_trial(t)[0] == t.adl) for t in test])

    m = copy.deepcopy(rec).adapt(new)
    assert m.shift_ == (0, 1)
    assert acc(m) >= 0.95
    # the indicators follow the shared encoder and still answer
    emg = test[0].emg.T[:, :60]
    assert m.indicators_["a"].channel_vectors_ is m.classifier_.channel_vectors_
    assert np.isfinite(m.indicator_states(emg, "a", ["x", "y"])).all()
    back = ADLRecognizer.from_state(*m.to_state())
    W = m.windows_from_trial(test[1])
    np.testing.assert_array_equal(back.predict_proba(W), m.predict_proba(W))


def test_adl_adapt_explicit_grid_and_bad_input(rec):
    data = adl_dataset()
    t0 = data.select(trials=0).trials
    grid = (np.arange(12).reshape(3, 4).T).tolist()  # the default layout, written out
    m = copy.deepcopy(rec)
    m.set_params(electrode_grid=grid)
    m.adapt([_moved(t, 1.0, -1) for t in t0])
    assert m.shift_ == (0, -1)
    with pytest.raises(ValueError, match="no trials"):
        rec.adapt([])
    bad = Trial("S1", "a", 9, t0[0].emg[:, :10], t0[0].acc, t0[0].subtask, t0[0].segment,
                t0[0].force_state, t0[0].last_rep)
    with pytest.raises(ValueError, match="channels"):
        rec.adapt([bad])
    other = Trial("S1", "zzz", 9, t0[0].emg, t0[0].acc, t0[0].subtask, t0[0].segment,
                  t0[0].force_state, t0[0].last_rep)
    with pytest.raises(UnknownLabelError, match="zzz"):
        rec.adapt(Dataset([other]))
    with pytest.raises(ValueError, match="max_shift"):
        rec.adapt(t0, max_shift=(1, 2, 3))
    with pytest.raises(ValueError, match="electrode_grid"):
        ADLRecognizer(electrode_grid=[[0, 0]]).fit(t0)


# ----------------------------------------------------------------------------- real recordings
FLEX = Path(__file__).resolve().parents[3] / "shared" / "data" / "flexemg"


@pytest.mark.skipif(not (FLEX / "001-Session3Train").is_dir(),
                    reason="flexemg recordings not in ../shared/data/flexemg")
def test_flexemg_one_trial_recalibration():
    from shared_control.data import flexemg_windows, load_flexemg, load_flexemg_arraymap

    train = load_flexemg(FLEX / "001-Session1Train", trials=[1, 2, 3, 4])
    norm = (train.channel_min, train.channel_max)
    new = load_flexemg(FLEX / "001-Session3Train", trials=[1], normalization=norm)
    test = load_flexemg(FLEX / "001-Session3Test", trials=[1, 2], normalization=norm)
    Xtr, ytr = flexemg_windows(train, 5)
    Xa, ya = flexemg_windows(new, 5)
    Xte, yte = flexemg_windows(test, 5)
    clf = HDCClassifier(dim=2048, ngram=5, random_state=0).fit(Xtr, ytr)
    before = clf.score(Xte, yte)
    clf.adapt(Xa, ya, grid=load_flexemg_arraymap(FLEX / "arraymap.mat"))
    assert clf.score(Xte, yte) > max(0.9, before + 0.3)
