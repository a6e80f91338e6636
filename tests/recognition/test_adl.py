"""ADLRecognizer: windows, ADL prediction, last-repetition indicator, online update, errors."""

from __future__ import annotations

import numpy as np
import pytest
from recognition_data import DIM, C
from recognition_data import adl_trial as _trial

from shared_control.data import Dataset
from shared_control.errors import UnknownLabelError
from shared_control.recognition import ADLRecognizer, window_starts


@pytest.fixture(scope="module")
def data():
    trials = [_trial(a, k, 10 * k + (a == "b")) for a in ("a", "b") for k in range(4)]
    return Dataset(trials)


def test_window_starts():
    np.testing.assert_array_equal(window_starts(250, 100, 40), [0, 40, 80, 120])
    assert window_starts(99, 100, 40).size == 0


def test_fit_predict_and_windows(data):
    train = data.exclude(trials=3)
    test = data.select(trials=3)
    rec = ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3,
                        indicator_frames=10, random_state=0).fit(train)
    assert list(rec.classes_) == ["a", "b"]
    assert rec.recurrent_ == {"a": ("x", "y"), "b": ("x", "y")}
    for t in test:
        W = rec.windows_from_trial(t)
        starts = window_starts(t.n_frames, 40, 20)
        assert W.shape == (starts.size, C, 40)
        np.testing.assert_array_equal(W[1], t.emg[20:60].T)
        assert np.mean(rec.predict(W) == t.adl) >= 0.9
        labels, st = rec.predict_trial(t)  # same windows, encoded once
        np.testing.assert_array_equal(labels, rec.predict(W))
        np.testing.assert_array_equal(st, starts)
        p = rec.predict_proba(W)
        np.testing.assert_allclose(p.sum(axis=1), 1.0)
        np.testing.assert_array_equal(rec.classes_[p.argmax(axis=1)], labels)


def test_indicator_detects_last_repetition(data):
    rec = ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3,
                        indicator_frames=10, random_state=0).fit(data.exclude(trials=3))
    for t in data.select(trials=3):
        X, y, names = rec.indicator_windows(t)
        assert X.shape == (6, C, 10) and y.sum() == 2 and names[:2] == ["x", "y"]
        p = rec.predict_last_rep_proba(X, adl=t.adl, subtask=names)
        assert np.all((p > 0.5) == y)
        p_any = rec.predict_last_rep_proba(X, adl=t.adl)
        assert np.all((p_any > 0.5) == y)
        one = rec.predict_last_rep_proba(X[0], adl=t.adl, subtask="x")
        assert isinstance(one, float) and 0.0 <= one <= 1.0
        # a sub-task outside the loop never recurs
        assert rec.predict_last_rep_proba(X[0], adl=t.adl, subtask="reach") == 0.0
    with pytest.raises(UnknownLabelError, match="zzz"):
        rec.predict_last_rep_proba(X, adl="zzz")


def test_adl_prototypes_option_and_partial_fit(data):
    rec = ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3, prototypes="adl",
                        indicator=False, random_state=0).fit(data.select(trials=[0]))
    assert list(rec.classifier_.classes_) == ["a", "b"]
    n0 = rec.classifier_.n_examples_.copy()
    rec.partial_fit(data.select(trials=[1, 2]))
    assert np.all(rec.classifier_.n_examples_ == 3 * n0)
    sub = ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3, indicator=False,
                        random_state=0).fit(data.select(trials=[0]))
    before = len(sub.classifier_.classes_)
    sub.partial_fit(data.select(trials=[1, 2]))
    assert len(sub.classifier_.classes_) >= before
    assert np.mean(sub.predict(sub.windows_from_trial(data.select(trials=3).trials[0]))
                   == "a") >= 0.9
    bad = _trial("c", 0, 99)
    with pytest.raises(UnknownLabelError, match="'c'"):
        sub.partial_fit([bad])


def test_streaming_matches_windows(data):
    rec = ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3, indicator=False,
                        random_state=0).fit(data)
    t = data.trials[0]
    se = rec.streaming_encoder()
    for f in t.emg[:40]:
        se.push(f)
    np.testing.assert_array_equal(se.window_vector(),
                                  rec.classifier_.encode(t.emg[None, :40].transpose(0, 2, 1))[0])


def test_bad_input(data):
    rec = ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3,
                        random_state=0).fit(data)
    t = data.trials[0]
    W = rec.windows_from_trial(t)
    with pytest.raises(ValueError, match="channels"):
        rec.predict(W[:, :5])
    with pytest.raises(ValueError, match="3-D"):
        rec.predict(W[0])
    bad = W.copy()
    bad[0, 0, 0] = np.inf
    with pytest.raises(ValueError, match="infinite"):
        rec.predict(bad)
    with pytest.raises(ValueError, match="at least 3"):
        rec.predict(W[:, :, :2])
    with pytest.raises(ValueError, match="shorter than ngram"):
        ADLRecognizer(window_frames=2, ngram=3).fit(data)
    with pytest.raises(ValueError, match="no trial"):
        ADLRecognizer(dim=DIM, window_frames=10_000).fit(data)
    with pytest.raises(ValueError, match="prototypes"):
        ADLRecognizer(prototypes="x").fit(data)
    with pytest.raises(ValueError, match="no trials"):
        ADLRecognizer().fit([])
    # electrodes lifting off: flat channels still give predictions
    flat = W.copy()
    flat[:, :6] = 0.0
    assert rec.predict(flat).shape == (W.shape[0],)


def test_clone_and_determinism(data):
    from sklearn.base import clone

    rec = ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3, random_state=5)
    assert clone(rec).get_params() == rec.get_params()
    a = rec.fit(data)
    b = clone(rec).fit(data)
    W = a.windows_from_trial(data.trials[0])
    np.testing.assert_array_equal(a.predict_proba(W), b.predict_proba(W))
