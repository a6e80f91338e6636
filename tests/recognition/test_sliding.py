"""SubtaskStream: frame-by-frame features and posteriors equal the compiled full transform."""

from __future__ import annotations

import numpy as np
import pytest
from recognition_data import motions

from shared_control.recognition import (
    CompiledSubtask,
    SubtaskClassifier,
    SubtaskStream,
    derived_channels,
)


def _fit(features, n_frames=40, n_kernels=840, n_axes=3, classes=3, classifier="ridge"):
    X, y = motions(n=30, t=n_frames, seed=0)
    keep = np.isin(y, ["still", "sway", "shake"][:classes])
    clf = SubtaskClassifier(n_kernels=n_kernels, features=features, classifier=classifier,
                            random_state=0).fit(X[keep, :n_axes], y[keep])
    return clf.compile()


def _walk(n, n_axes, seed=1, step=0.05):
    # A random-walk accelerometer around gravity on the last axis.
    rng = np.random.default_rng(seed)
    return np.cumsum(step * rng.standard_normal((n, n_axes)), axis=0) + np.eye(n_axes)[-1]


def _check_stream(c: CompiledSubtask, acc: np.ndarray, window: int, every: int = 1,
                  query_every: int = 1, queries=None) -> SubtaskStream:
    # Push acc frame by frame, querying every `every` frames from the first full window (or
    # at the frame counts in `queries`), and compare each query with the full transform.
    s = c.stream(window, query_every)
    for t in range(acc.shape[0]):
        s.push(acc[t])
        assert s.n_frames == t + 1
        if t + 1 < window:
            continue
        if (t + 1 not in queries) if queries is not None else (t + 1 - window) % every:
            continue
        win = acc[t + 1 - window : t + 1].T
        np.testing.assert_array_equal(s.window(), win)
        np.testing.assert_array_equal(s.transform(), c.transform(win[None])[0])
        np.testing.assert_allclose(s.predict_proba(), c.predict_proba(win[None])[0],
                                   rtol=0, atol=1e-12)
    return s


@pytest.fixture(scope="module")
def derived():
    return _fit(("raw", "mstd", "jerk"))


@pytest.mark.parametrize("features", [("raw",), ("raw", "mstd", "jerk"), ("mstd", "jerk")])
def test_stream_equals_full_transform_at_every_frame(features):
    c = _fit(features)
    acc = _walk(260, 3)
    _check_stream(c, acc, 40)
    _check_stream(c, acc, 40, every=4, query_every=4)


@pytest.fixture(scope="module")
def long():
    c = _fit(("raw", "mstd", "jerk"), n_frames=100, n_kernels=2000)
    assert c.parameters[2].max() >= 8
    return c


def test_stream_on_100_frame_windows_with_large_dilations(long):
    _check_stream(long, _walk(330, 3, seed=3), 100)


@pytest.mark.parametrize("query_every", [2, 5, 7])
def test_prepared_queries_on_schedule(long, query_every):
    # The controller's use: a query every k frames, the pushes in between prepare it.
    _check_stream(long, _walk(330, 3, seed=11), 100, every=query_every,
                  query_every=query_every)


def test_prepared_queries_off_schedule(long):
    # Queries at random frame counts (skipped, early, late, repeated frames apart) with a
    # stream expecting one every 5 frames: each is exact whatever was prepared.
    rng = np.random.default_rng(12)
    queries = set((100 + np.cumsum(rng.integers(1, 9, 60))).tolist()) | {100, 101, 102}
    _check_stream(long, _walk(400, 3, seed=12), 100, query_every=5, queries=queries)
    # every frame with a stream expecting every 5th (each query restarts the preparation)
    _check_stream(long, _walk(160, 3, seed=13), 100, query_every=5)


def test_pushes_prepare_the_expected_window_in_even_slices(long):
    # White box: the k - 1 pushes before an expected query prepare its window through its
    # next-to-last frame, in nondecreasing slices; the query's own push prepares nothing.
    k, w = 5, 100
    acc = _walk(200, 3, seed=14)
    s = long.stream(w, k)
    s.fill(acc[:w])
    s.transform()
    done = []
    for t in range(w, w + k):
        s.push(acc[t])
        done.append((int(s._st[0]), int(s._st[1])))
    t_last = w + k - 1
    assert [d[0] for d in done] == [t_last] * k
    steps = [d[1] for d in done]
    assert steps[k - 2] == steps[k - 1] == w - 2
    assert np.all(np.diff(steps[:k - 1]) > 0)
    win = acc[w + k - w : w + k].T
    np.testing.assert_array_equal(s.transform(), long.transform(win[None])[0])
    assert int(s._st[1]) == w - 1


def test_prepared_after_reset_and_fill(long):
    # A half-prepared window must not survive reset or fill, even for the same frame count.
    k, w = 5, 100
    a, b = _walk(220, 3, seed=15), _walk(220, 3, seed=16)
    s = long.stream(w, k)
    for t in range(w - 2):
        s.push(a[t])
    assert int(s._st[0]) == w - 1 and int(s._st[1]) >= 0  # the first window, in preparation
    s.reset()
    for t in range(w):
        s.push(b[t])
    np.testing.assert_array_equal(s.transform(), long.transform(b[:w].T[None])[0])
    for t in range(w, w + 3):
        s.push(b[t])
    s.fill(a[:w - 2])  # shorter than the window: the first full window is expected
    for t in range(w - 2, w + 2 * k):
        s.push(a[t])
        if (t + 1 - w) % k == 0:
            win = a[t + 1 - w : t + 1].T
            np.testing.assert_array_equal(s.transform(), long.transform(win[None])[0])
    s.fill(b[10:10 + w + 3])  # then a query right after the fill, and on schedule after it
    np.testing.assert_array_equal(s.transform(), long.transform(b[13:13 + w].T[None])[0])
    for t in range(10 + w + 3, 10 + w + 3 + 3 * k):
        s.push(b[t])
        if (t + 1 - (10 + w + 3)) % k == 0:
            win = b[t + 1 - w : t + 1].T
            np.testing.assert_array_equal(s.transform(), long.transform(win[None])[0])
    s.fill(a[:w + 7])  # no query after this fill: the schedule goes on from its end
    for t in range(w + 7, w + 7 + 2 * k):
        s.push(a[t])
    assert int(s._st[0]) == w + 7 + 2 * k - 1 and int(s._st[1]) == w - 2
    win = a[7 + 2 * k : w + 7 + 2 * k].T
    np.testing.assert_array_equal(s.transform(), long.transform(win[None])[0])


@pytest.mark.parametrize("q", [1, 2, 4])
def test_fill_prepares_a_query_that_comes_sooner_than_a_period(long, q):
    # White box: a query q < k frames after the fill finds its window prepared through the
    # next-to-last frame (an ADL switch just before a classification), and stays exact.
    k, w = 5, 100
    acc = _walk(260, 3, seed=17)
    s = long.stream(w, k)
    s.fill(acc[:w + 20], next_query_in=q)
    for t in range(w + 20, w + 20 + q):
        s.push(acc[t])
    t_last = w + 20 + q - 1
    assert int(s._st[0]) == t_last and int(s._st[1]) == w - 2
    np.testing.assert_array_equal(s.transform(),
                                  long.transform(acc[t_last + 1 - w : t_last + 1].T[None])[0])
    for t in range(t_last + 1, t_last + 1 + 2 * k):  # then on schedule from that query
        s.push(acc[t])
    assert int(s._st[0]) == t_last + 2 * k and int(s._st[1]) == w - 2
    np.testing.assert_array_equal(s.transform(),
                                  long.transform(acc[t_last + 1 + 2 * k - w : t_last + 1 + 2 * k]
                                                 .T[None])[0])


def test_fill_checks_next_query_in(long):
    s = long.stream(100, 5)
    s.fill(_walk(100, 3, seed=18))
    before = s.transform()
    for bad in (0, 6, 2.0, True, "2"):
        with pytest.raises(ValueError, match="next_query_in"):
            s.fill(_walk(100, 3, seed=19), next_query_in=bad)
    np.testing.assert_array_equal(s.transform(), before)  # left unchanged


@pytest.mark.parametrize("features", [("raw",), ("raw", "mstd", "jerk")])
def test_univariate(features):
    c = _fit(features, n_axes=1)
    assert c.n_axes == 1
    _check_stream(c, _walk(200, 1, seed=4), 40)
    _check_stream(c, _walk(200, 1, seed=4), 40, every=5, query_every=5)


@pytest.mark.parametrize("classifier", ["ridge", "logistic"])
def test_two_classes(classifier):
    c = _fit(("raw", "mstd", "jerk"), classes=2, classifier=classifier)
    assert c.coef.shape[0] == 1
    _check_stream(c, _walk(200, 3, seed=5), 40)


def test_window_other_than_the_training_length_and_shortest(derived):
    acc = _walk(200, 3, seed=6)
    _check_stream(derived, acc, 64, every=3)
    _check_stream(derived, acc, 64, every=3, query_every=3)
    _check_stream(derived, acc, derived.min_frames)
    _check_stream(derived, acc, derived.min_frames, every=5, query_every=5)
    with pytest.raises(ValueError, match="window_frames"):
        derived.stream(derived.min_frames - 1)


def test_moving_std_rounding_between_windows_is_recounted(derived):
    # A large offset with tiny noise and flat stretches: the window-local cumulative sums
    # round the moving std differently from window to window, so cached positions must be
    # recounted at query time. Check the data really does that, then that the stream is exact.
    rng = np.random.default_rng(7)
    acc = 50.0 + 1e-5 * np.round(rng.standard_normal((200, 3)), 1)
    acc[60:90] = acc[60]
    w = 40
    a = derived_channels(acc[0:w].T[None], ("mstd",), 10)[0].astype(np.float32)
    b = derived_channels(acc[1:w + 1].T[None], ("mstd",), 10)[0].astype(np.float32)
    assert np.any(a[:, 10:] != b[:, 9:-1])
    _check_stream(derived, acc, w)
    _check_stream(derived, acc, w, every=5, query_every=5)
    _check_stream(derived, acc, w, query_every=5, queries={40, 43, 47, 52, 53, 61, 90, 99})


def _reference_c(z: np.ndarray, d: int, combo, taps) -> np.ndarray:
    # A kernel's output over the window, in float32 and in aeon's order of additions.
    n_ch, n = z.shape
    p = 4 * d
    a = np.zeros((n_ch, n + 2 * p), np.float32)
    g = np.zeros_like(a)
    a[:, p:p + n] = -z
    g[:, p:p + n] = np.float32(3) * z
    ca = a[:, p:p + n].copy()
    for k in (0, 1, 2, 3, 5, 6, 7, 8):
        ca = ca + a[:, p + (k - 4) * d : p + (k - 4) * d + n]
    cc = ca
    for i in taps:
        cc = cc + g[:, p + (i - 4) * d : p + (i - 4) * d + n]
    out = np.zeros(n, np.float32)
    for ch in combo:
        out = out + cc[ch]
    return out


@pytest.mark.parametrize("n_axes", [3, 1])
def test_biases_at_kernel_outputs_still_agree(n_axes):
    # Biases equal to kernel outputs (and one float32 step below) of the streamed windows:
    # any difference in the float32 rounding of an output would flip a comparison.
    c0 = _fit(("raw", "mstd", "jerk") if n_axes == 3 else ("raw",), n_axes=n_axes)
    ncpc, idx, dil, _, _ = c0.parameters
    acc = _walk(120, n_axes, seed=8)
    w = 40
    rng = np.random.default_rng(9)
    starts = np.concatenate([[0], np.cumsum(ncpc)[:-1]])
    m = 8
    biases = []
    for j, d in enumerate(dil):
        for k in range(84):
            g = 84 * j + k
            combo = idx[starts[g]:starts[g] + ncpc[g]] if c0.n_axes * len(c0.features) > 1 \
                else [0]
            s = int(rng.integers(0, acc.shape[0] - w + 1))
            z = derived_channels(acc[s:s + w].T[None], c0.features, c0.std_frames)[0]
            out = _reference_c(z.astype(np.float32), int(d), combo, c0._indices[k])
            v = rng.choice(out, m // 2)
            biases.append(np.concatenate([v, np.nextafter(v, np.float32(-np.inf))]))
    nf = 84 * m * dil.size
    params = (ncpc, idx, dil, np.full(dil.size, m, dtype=np.int32), np.concatenate(biases))
    c = CompiledSubtask(c0.labels, c0.classes, params, np.zeros(nf), np.ones(nf),
                        rng.standard_normal((c0.coef.shape[0], nf)), c0.intercept,
                        features=c0.features, std_frames=c0.std_frames, n_axes=n_axes)
    _check_stream(c, acc, w)
    _check_stream(c, acc, w, every=5, query_every=5)


def test_reset_and_fill(derived):
    acc = _walk(150, 3, seed=10)
    s = derived.stream(40)
    assert isinstance(s, SubtaskStream)
    for t in range(90):
        s.push(acc[t])
    want = derived.predict_proba(acc[50:90].T[None])[0]
    np.testing.assert_array_equal(s.predict_proba(), want)
    s.reset()
    assert s.n_frames == 0
    with pytest.raises(ValueError, match="40 frames"):
        s.predict_proba()
    for t in range(100, 139):
        s.push(acc[t])
    with pytest.raises(ValueError, match="39 pushed"):
        s.transform()
    s.push(acc[139])
    np.testing.assert_array_equal(s.predict_proba(),
                                  derived.predict_proba(acc[100:140].T[None])[0])
    s.fill(acc[20:75])  # more than a window: the last 40 frames count
    assert s.n_frames == 55
    np.testing.assert_array_equal(s.predict_proba(),
                                  derived.predict_proba(acc[35:75].T[None])[0])
    s.push(acc[75])
    np.testing.assert_array_equal(s.predict_proba(),
                                  derived.predict_proba(acc[36:76].T[None])[0])


def test_bad_frames_are_rejected(derived):
    s = derived.stream(40)
    s.fill(_walk(40, 3))
    before = s.transform()
    for bad in (np.zeros(2), np.zeros((1, 3)), [0.0, np.nan, 1.0], [np.inf, 0.0, 0.0]):
        with pytest.raises(ValueError, match="frame"):
            s.push(bad)
    for bad in (np.zeros((5, 2)), np.zeros(3), np.zeros((0, 3)), np.full((4, 3), np.nan)):
        with pytest.raises(ValueError, match="frames"):
            s.fill(bad)
    assert s.n_frames == 40
    np.testing.assert_array_equal(s.transform(), before)
    with pytest.raises(ValueError, match="window_frames"):
        derived.stream(40.5)
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="query_every"):
            derived.stream(40, bad)


@pytest.mark.parametrize("query_every", [3, 5])
def test_pushes_that_do_not_prepare_give_the_same_features(derived, query_every):
    # A frame with other heavy work skips its share of the next query's preparation: the
    # next push or the query does it, and the features stay the full transform's.
    acc = _walk(220, 3, seed=4)
    s = derived.stream(40, query_every)
    light = np.random.default_rng(0).random(acc.shape[0]) < 0.3
    for t in range(acc.shape[0]):
        s.push(acc[t], prepare=not light[t])
        if t + 1 >= 40 and (t + 1 - 40) % query_every == 0:
            win = acc[t + 1 - 40 : t + 1].T
            np.testing.assert_array_equal(s.transform(), derived.transform(win[None])[0])
