"""HDCClassifier: encoder kernels, learning, probabilities, online updates, bad input."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from sklearn.base import clone

from shared_control import hdc
from shared_control.errors import UnknownLabelError
from shared_control.recognition import HDCClassifier
from shared_control.recognition import _kernels as K

DIM = 1024


def _blobs(n=60, c=8, t=12, k=3, noise=0.25, seed=0):
    rng = np.random.default_rng(seed)
    means = rng.random((k, c))
    y = np.arange(n) % k
    X = means[y][:, :, None] + noise * rng.standard_normal((n, c, t))
    return X, np.array([f"c{v}" for v in y])


# --------------------------------------------------------------------------------- kernels
@pytest.mark.parametrize("n_channels", [1, 2, 7, 59, 64])
def test_spatial_kernel_equals_bundle_of_bound_vectors(n_channels):
    rng = np.random.default_rng(1)
    dim = 1000  # not a multiple of 64: padding bits must stay zero
    ids = hdc.random(n_channels, dim, rng)
    levels = hdc.LevelMemory(5, dim, random_state=2).vectors
    table = np.ascontiguousarray(ids[:, None, :] ^ levels[None, :, :])
    lv = rng.integers(0, 5, size=(4, n_channels)).astype(np.intp)
    tie = hdc.random(1, dim, rng)[0]
    out = np.empty((4, hdc.n_words(dim)), dtype=np.uint64)
    K.spatial_encode(lv, table, tie, out)
    for t in range(4):
        bound = table[np.arange(n_channels), lv[t]]
        counts = hdc.unpack(bound, dim).sum(axis=0)
        tie_bits = hdc.unpack(tie, dim).astype(bool)
        want = (2 * counts > n_channels) | ((2 * counts == n_channels) & tie_bits)
        np.testing.assert_array_equal(out[t], hdc.pack(want))
    assert not np.any(out[:, -1] & ~hdc.tail_mask(dim))


def test_rho_matches_hdc_permute_and_ngram_definition():
    dim = 1000
    rng = np.random.default_rng(3)
    s = hdc.random(6, dim, rng)
    r = np.empty_like(s)
    K.rho(s, dim, r)
    np.testing.assert_array_equal(r, hdc.permute(s, 1, dim=dim))
    g = np.empty((3, s.shape[1]), dtype=np.uint64)
    K.ngrams(s, 4, dim, g)
    want = (hdc.permute(s[1], 3, dim=dim) ^ hdc.permute(s[2], 2, dim=dim)
            ^ hdc.permute(s[3], 1, dim=dim) ^ s[4])
    np.testing.assert_array_equal(g[1], want)


@pytest.mark.parametrize("length", [5, 6])
def test_window_majority_matches_counts(length):
    dim = 300
    rng = np.random.default_rng(4)
    x = hdc.random(20, dim, rng)
    tie = hdc.random(1, dim, rng)[0]
    out = np.empty((2, x.shape[1]), dtype=np.uint64)
    K.window_majority(x, np.array([0, 9], dtype=np.intp), length, tie, out)
    for i, s in enumerate((0, 9)):
        c = hdc.unpack(x[s : s + length], dim).sum(axis=0)
        want = (2 * c > length) | ((2 * c == length) & hdc.unpack(tie, dim).astype(bool))
        np.testing.assert_array_equal(out[i], hdc.pack(want))


# -------------------------------------------------------------------------------- learning
def test_fit_predict_separable_and_attributes():
    X, y = _blobs()
    clf = HDCClassifier(dim=DIM, ngram=3, random_state=0).fit(X[:45], y[:45])
    assert list(clf.classes_) == ["c0", "c1", "c2"]
    assert clf.n_channels_ == 8
    assert clf.channel_low_.shape == (8,) and np.all(clf.channel_high_ >= clf.channel_low_)
    assert np.mean(clf.predict(X[45:]) == y[45:]) >= 0.9
    p = clf.predict_proba(X[45:])
    assert p.shape == (15, 3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    np.testing.assert_array_equal(clf.classes_[p.argmax(axis=1)], clf.predict(X[45:]))
    s = clf.decision_function(X[45:])
    assert s.shape == (15, 3) and np.all((s >= 0) & (s <= 1))


def test_deterministic_with_seed_and_clone():
    X, y = _blobs()
    a = HDCClassifier(dim=DIM, random_state=7).fit(X, y)
    b = clone(a).fit(X, y)
    np.testing.assert_array_equal(a.encode(X), b.encode(X))
    c = HDCClassifier(dim=DIM, random_state=8).fit(X, y)
    assert not np.array_equal(a.encode(X), c.encode(X))
    assert clone(a).get_params() == a.get_params()
    d = pickle.loads(pickle.dumps(a))
    np.testing.assert_array_equal(d.predict(X), a.predict(X))


def test_binary_decision_function_is_difference():
    X, y = _blobs(k=2)
    clf = HDCClassifier(dim=DIM, random_state=0).fit(X, y)
    s = clf.similarity(X)
    np.testing.assert_allclose(clf.decision_function(X), s[:, 1] - s[:, 0])


def test_partial_fit_equals_fit_on_all_data():
    X, y = _blobs()
    full = HDCClassifier(dim=DIM, clip_quantile=0.0, random_state=0).fit(X, y)
    online = HDCClassifier(dim=DIM, clip_quantile=0.0, random_state=0)
    online.init_encoder(X.transpose(0, 2, 1).reshape(-1, X.shape[1]))  # same value range
    online.classes_ = np.unique(y)
    online._start_memory()
    online.partial_fit(X[:30], y[:30])
    online.partial_fit(X[30:], y[30:])
    np.testing.assert_array_equal(online.memory_.prototypes[np.argsort(online.memory_.classes)],
                                  full.memory_.prototypes[np.argsort(full.memory_.classes)])
    np.testing.assert_array_equal(online.n_examples_, [20, 20, 20])


def test_partial_fit_updates_without_refitting_and_rejects_unknown_labels():
    X, y = _blobs()
    clf = HDCClassifier(dim=DIM, random_state=0)
    clf.partial_fit(X[:6], y[:6], classes=["c0", "c1", "c2", "c3"])
    low = clf.channel_low_.copy()
    clf.partial_fit(X[6:], y[6:])
    np.testing.assert_array_equal(clf.channel_low_, low)  # encoder frozen after first call
    assert clf.n_examples_.tolist() == [20, 20, 20, 0]
    # a declared class without examples is never predicted
    assert "c3" not in set(clf.predict(X))
    with pytest.raises(UnknownLabelError, match="c9"):
        clf.partial_fit(X[:2], np.array(["c0", "c9"]))


def test_streaming_encoder_matches_batch_transform():
    X, y = _blobs(t=30)
    clf = HDCClassifier(dim=DIM, ngram=4, random_state=0).fit(X, y)
    se = clf.streaming_encoder(10)
    stream = np.concatenate([X[0], X[1]], axis=1)  # (c, 60)
    for t in range(stream.shape[1]):
        se.push(stream[:, t])
        if t >= 9:
            want = clf.encode(stream[None, :, t - 9 : t + 1])[0]
            np.testing.assert_array_equal(se.window_vector(), want)
    assert se.predict() == clf.predict(stream[None, :, -10:])[0]
    se.reset()
    with pytest.raises(ValueError, match="frames pushed"):
        se.window_vector()
    with pytest.raises(ValueError, match="NaN"):
        se.push(np.full(8, np.nan))
    with pytest.raises(ValueError, match="shape"):
        se.push(np.zeros(9))


# ------------------------------------------------------------------------------- bad input
def test_bad_input_raises_clear_errors():
    X, y = _blobs()
    clf = HDCClassifier(dim=DIM, ngram=3, random_state=0).fit(X, y)
    with pytest.raises(ValueError, match="3-D"):
        clf.predict(X[0])
    with pytest.raises(ValueError, match="channels"):
        clf.predict(X[:, :5])
    bad = X[:2].copy()
    bad[1, 2, 4] = np.nan
    with pytest.raises(ValueError, match=r"NaN.*case 1, channel 2"):
        clf.predict(bad)
    bad[1, 2, 4] = np.inf
    with pytest.raises(ValueError, match="infinite"):
        clf.predict(bad)
    with pytest.raises(ValueError, match="at least 3"):
        clf.predict(X[:, :, :2])
    with pytest.raises(ValueError, match="labels"):
        HDCClassifier(dim=DIM).fit(X, y[:-1])
    with pytest.raises(ValueError, match="ngram"):
        HDCClassifier(dim=DIM, ngram=0).fit(X, y)
    with pytest.raises(ValueError, match="n_levels"):
        HDCClassifier(dim=DIM, n_levels=1).fit(X, y)
    with pytest.raises(ValueError, match="temperature"):
        HDCClassifier(dim=DIM, temperature=0).fit(X, y)


def test_flat_channels_do_not_crash():
    X, y = _blobs(c=20)
    Xf = X.copy()
    Xf[:, 3] = 5.0  # flat already in training
    clf = HDCClassifier(dim=DIM, random_state=0).fit(Xf, y)
    Xt = X.copy()
    Xt[:, :10] = 0.0  # half the electrodes lift off at test time
    assert clf.predict(Xt).shape == (60,)
    assert np.isfinite(clf.predict_proba(Xt)).all()


@pytest.mark.parametrize("encoder", ["level", "weighted"])
def test_spatial_encoders_match_a_numpy_reference(encoder):
    """Both encoders, with dead channels left out, against plain numpy arithmetic."""
    X, y = _blobs(c=9)
    clf = HDCClassifier(dim=DIM, missing_value=0.0, encoder=encoder, n_levels=21,
                        random_state=0).fit(X, y)
    frame = X[0, :, :1].T.copy()  # (1, 9)
    frame[0, [2, 5]] = 0.0
    got = clf.encode_frames(frame)[0]
    lv = np.empty(frame.shape, dtype=np.intp)
    K.quantize_frames(frame, clf.channel_low_, clf._inv_span, clf.n_levels_, False, 0.0, lv)
    keep = [j for j in range(9) if j not in (2, 5)]
    tie = hdc.unpack(clf._spatial_tie, DIM).astype(bool)
    if encoder == "level":
        bound = clf.channel_vectors_[keep] ^ clf.level_vectors_[lv[0, keep]]
        counts = hdc.unpack(bound, DIM).sum(axis=0)
        want = (2 * counts > 7) | ((2 * counts == 7) & tie)
    else:
        bipolar = 2 * hdc.unpack(clf.channel_vectors_[keep], DIM).astype(np.int64) - 1
        total = (lv[0, keep][:, None] * bipolar).sum(axis=0)
        assert clf.anchor_weight_ > 0
        anchor = 2 * hdc.unpack(clf.anchor_vector_, DIM).astype(np.int64) - 1
        total = total + clf.anchor_weight_ * anchor
        want = (total > 0) | ((total == 0) & tie)
    np.testing.assert_array_equal(got, hdc.pack(want))
    # the streaming path agrees
    se = clf.streaming_encoder(clf.ngram)
    np.testing.assert_array_equal(se.push(frame[0]), got)
    # without missing_value the zero is data (lowest level) and the vector differs
    plain = HDCClassifier(dim=DIM, encoder=encoder, n_levels=21, random_state=0).fit(X, y)
    assert not np.array_equal(plain.encode_frames(frame)[0], got)
