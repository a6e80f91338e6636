"""ADLStream and StreamingEncoder.partial_vector: frame-by-frame equals batch encoding."""

from __future__ import annotations

import numpy as np
import pytest
from recognition_data import DIM, adl_dataset

from shared_control import hdc
from shared_control.errors import UnknownLabelError
from shared_control.recognition import ADLRecognizer, ADLStream


@pytest.fixture(scope="module")
def rec():
    return ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3,
                         indicator_frames=10, random_state=0).fit(adl_dataset().exclude(trials=3))


@pytest.fixture(scope="module")
def trial():
    return adl_dataset().select(trials=3).trials[1]


def test_partial_vector_is_the_bundle_of_the_ngrams_so_far(rec, trial):
    clf = rec.classifier_
    enc = clf.streaming_encoder(40)
    with pytest.raises(ValueError, match="n-gram"):
        enc.partial_vector()
    g = clf.ngrams(clf.encode_frames(trial.emg[:50]))
    for t in range(50):
        enc.push(trial.emg[t])
        if t + 1 < clf.ngram:
            continue
        m = min(t + 1, 40) - clf.ngram + 1
        last = t + 1 - clf.ngram  # index of the newest n-gram
        want = clf.bundle_windows(g, np.array([last - m + 1]), m)[0]
        np.testing.assert_array_equal(enc.partial_vector(), want)
    np.testing.assert_array_equal(enc.partial_vector(), enc.window_vector())


def test_stream_matches_the_recognizer(rec, trial):
    s = rec.stream()
    assert isinstance(s, ADLStream) and s.window_frames == 40
    assert s.min_frames == 3
    with pytest.raises(ValueError, match="frames"):
        s.adl_proba()
    labels = ["reach", "x", "y", "done"]
    for t in range(trial.n_frames):
        s.push(trial.emg[t])
        assert s.n_frames == t + 1
        if t + 1 in (3, 20, 40, 41, 77, trial.n_frames):
            k = min(t + 1, 40)
            win = trial.emg[t + 1 - k : t + 1].T
            np.testing.assert_array_equal(s.window(), win)
            if t + 1 >= 40:
                np.testing.assert_allclose(s.adl_proba(), rec.predict_proba(win[None])[0])
            np.testing.assert_array_equal(s.indicator_states(trial.adl, labels),
                                          rec.indicator_states(win, trial.adl, labels))
    s.reset()
    assert s.n_frames == 0
    with pytest.raises(ValueError):
        s.indicator_states("a", labels)


def test_indicator_states_match_predict_last_rep(rec, trial):
    emg = trial.emg[:110].T
    labels = ["x", "y", "reach"]
    got = rec.indicator_states(emg, trial.adl, labels)
    for i, lab in enumerate(labels):
        assert got[i] == pytest.approx(rec.predict_last_rep_proba(emg, trial.adl, subtask=lab))
    assert got[2] == 0.0  # "reach" never recurs
    with pytest.raises(UnknownLabelError, match="zzz"):
        rec.indicator_states(emg, "zzz", labels)
    with pytest.raises(ValueError, match="channels"):
        rec.indicator_states(emg[:5], trial.adl, labels)
    with pytest.raises(ValueError, match="n_channels"):
        rec.indicator_states(emg[None], trial.adl, labels)


def test_stream_refuses_bad_frames(rec):
    s = rec.stream(20)
    with pytest.raises(ValueError, match="shape"):
        s.push(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        s.push(np.full(rec.n_channels_, np.nan))
    assert s.n_frames == 0
    with pytest.raises(ValueError, match="window_frames"):
        rec.stream(2)
    assert hdc.n_words(DIM) == rec.classifier_.n_words_


def test_recent_vector_is_the_bundle_of_the_last_frames_ngrams(rec, trial):
    clf = rec.classifier_
    enc = clf.streaming_encoder(40)
    g = clf.ngrams(clf.encode_frames(trial.emg[:90]))
    for t in range(90):
        enc.push(trial.emg[t])
        for k in (clf.ngram, 12, 40):
            if t + 1 < k:
                with pytest.raises(ValueError, match="pushed"):
                    enc.recent_vector(k)
                continue
            m = k - clf.ngram + 1
            last = t + 1 - clf.ngram  # index of the newest n-gram
            want = clf.bundle_windows(g, np.array([last - m + 1]), m)[0]
            np.testing.assert_array_equal(enc.recent_vector(k), want)
    np.testing.assert_array_equal(enc.recent_vector(40), enc.window_vector())
    with pytest.raises(ValueError, match="window_frames"):
        enc.recent_vector(41)
    with pytest.raises(ValueError, match=rf"^frames must be an integer in \[{clf.ngram}, inf\)"):
        enc.recent_vector(clf.ngram - 1)


def test_recent_adl_proba_recognises_the_last_frames_alone(rec):
    # Another ADL's frames after a trial: the recent window sees them before the whole one.
    a, b = adl_dataset().select(trials=3).trials[:2]
    assert a.adl != b.adl
    s = rec.stream()
    for f in a.emg[:40]:
        s.push(f)
    for f in b.emg[:15]:
        s.push(f)
    recent = s.recent_adl_proba(15)
    np.testing.assert_allclose(recent, rec.predict_proba(b.emg[:15].T[None])[0])
    assert rec.classes_[np.argmax(recent)] == b.adl
    assert recent[list(rec.classes_).index(b.adl)] > s.adl_proba()[list(rec.classes_).index(b.adl)]
