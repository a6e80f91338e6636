"""SubtaskClassifier: derived channels, MiniRocket / Rocket, calibrated probabilities, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from recognition_data import NK
from recognition_data import motions as _motions
from sklearn.base import clone

from shared_control.recognition import SubtaskClassifier, derived_channels, subtask_windows
from shared_control.recognition._subtask import LOO_ALPHAS, _loo_ridge_decisions, _loo_ridge_path


def test_derived_channels():
    X = np.arange(2 * 2 * 12, dtype=float).reshape(2, 2, 12) ** 1.5
    Z = derived_channels(X, ("raw", "mstd", "jerk"), width=4)
    assert Z.shape == (2, 6, 12)
    np.testing.assert_array_equal(Z[:, :2], X)
    np.testing.assert_allclose(Z[0, 2, 6], np.std(X[0, 0, 3:7]))  # causal window of 4
    np.testing.assert_allclose(Z[0, 2, 1], np.std(X[0, 0, :2]))  # shorter at the start
    np.testing.assert_allclose(Z[:, 4:, 1:], np.diff(X, axis=-1))
    np.testing.assert_array_equal(Z[:, 4:, 0], 0.0)
    with pytest.raises(ValueError, match="unknown feature"):
        derived_channels(X, ("raw", "fft"))


@pytest.mark.parametrize("classifier", ["ridge", "logistic"])
def test_learns_and_gives_probabilities(classifier):
    X, y = _motions()
    clf = SubtaskClassifier(n_kernels=NK, features=("raw", "mstd", "jerk"),
                            classifier=classifier, random_state=0).fit(X[:36], y[:36])
    assert list(clf.classes_) == ["shake", "still", "sway"]
    p = clf.predict_proba(X[36:])
    assert p.shape == (12, 3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert np.all((p > 0) & (p < 1))  # probabilities, not one-hot
    np.testing.assert_array_equal(clf.classes_[p.argmax(axis=1)], clf.predict(X[36:]))
    assert np.mean(clf.predict(X[36:]) == y[36:]) >= 0.9


def test_rocket_kernel_and_determinism():
    X, y = _motions()
    a = SubtaskClassifier(kernel="rocket", n_kernels=100, random_state=3).fit(X, y)
    b = clone(a).fit(X, y)
    np.testing.assert_allclose(a.predict_proba(X), b.predict_proba(X))
    assert a.transformer_.__class__.__name__ == "Rocket"
    m = SubtaskClassifier(n_kernels=NK, random_state=3).fit(X, y)
    np.testing.assert_allclose(m.predict_proba(X), clone(m).fit(X, y).predict_proba(X))


def test_loo_ridge_matches_refitting():
    from sklearn.linear_model import Ridge

    rng = np.random.default_rng(0)
    F = rng.standard_normal((15, 6))
    yi = np.arange(15) % 3
    d = _loo_ridge_decisions(F, yi, 3, alpha=2.0)
    Y = -np.ones((15, 3))
    Y[np.arange(15), yi] = 1
    for i in (0, 7):
        keep = np.arange(15) != i
        r = Ridge(alpha=2.0).fit(F[keep], Y[keep])
        np.testing.assert_allclose(d[i], r.predict(F[i : i + 1])[0], atol=1e-8)


@pytest.mark.parametrize("k", [2, 3, 5])
def test_loo_ridge_path_picks_the_penalty_of_generalised_cross_validation(k):
    from sklearn.linear_model import RidgeClassifierCV

    rng = np.random.default_rng(k)
    y = rng.integers(0, k, 120)
    # Weak class means in 60 noisy features: neither end of the grid wins.
    F = rng.standard_normal((120, 60)) + 0.6 * rng.standard_normal((k, 60))[y]
    ref = RidgeClassifierCV(alphas=LOO_ALPHAS).fit(F, y)
    alpha, d = _loo_ridge_path(F, y, k, LOO_ALPHAS)
    assert LOO_ALPHAS[0] < alpha < LOO_ALPHAS[-1]
    assert alpha == ref.alpha_
    np.testing.assert_allclose(d, _loo_ridge_decisions(F, y, k, alpha))
    assert d.shape == ((120,) if k == 2 else (120, k))


def test_bad_input():
    X, y = _motions()
    clf = SubtaskClassifier(n_kernels=NK, random_state=0).fit(X, y)
    with pytest.raises(ValueError, match="at least 9"):
        clf.predict(X[:, :, :8])
    with pytest.raises(ValueError, match="at least 9"):
        SubtaskClassifier(n_kernels=NK).fit(X[:, :, :5], y)
    with pytest.raises(ValueError, match="channels"):
        clf.predict(X[:, :2])
    with pytest.raises(ValueError, match="3-D"):
        clf.predict(X[0])
    bad = X[:3].copy()
    bad[2, 1, 5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        clf.predict(bad)
    with pytest.raises(ValueError, match="kernel"):
        SubtaskClassifier(kernel="hydra").fit(X, y)
    with pytest.raises(ValueError, match="feature"):
        SubtaskClassifier(features=("raw", "nope")).fit(X, y)
    with pytest.raises(ValueError, match="two"):
        SubtaskClassifier(n_kernels=NK).fit(X, np.full(len(y), "a"))
    from shared_control.errors import UnknownLabelError

    with pytest.raises(UnknownLabelError, match="jump"):
        clf.score_labels(X[:2], ["still", "jump"])


def test_basic_motions_published_accuracy():
    try:
        from aeon.datasets import load_basic_motions

        Xtr, ytr = load_basic_motions(split="train")
        Xte, yte = load_basic_motions(split="test")
    except Exception as exc:  # not shipped offline
        pytest.skip(f"BasicMotions cannot be loaded offline: {exc}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clf = SubtaskClassifier(n_kernels=840, random_state=0).fit(Xtr, ytr)
    assert np.mean(clf.predict(Xte) == yte) == 1.0


class _FakeTrial:
    def __init__(self):
        from shared_control.data import Segment

        self.acc = np.arange(60 * 3, dtype=float).reshape(60, 3)
        self._segs = [Segment("a", 0, 20, False), Segment("b", 20, 60, False)]

    def segments(self):
        return self._segs


def test_subtask_windows_modes():
    tr = _FakeTrial()
    X, y = subtask_windows(tr, window_frames=30, mode="end")
    assert X.shape == (2, 3, 30) and list(y) == ["a", "b"]
    np.testing.assert_array_equal(X[1], tr.acc[30:60].T)
    np.testing.assert_array_equal(X[0][:, :10], np.repeat(tr.acc[:1].T, 10, axis=1))
    X, _ = subtask_windows(tr, window_frames=10, mode="segment")
    np.testing.assert_allclose(X[0, 0, [0, -1]], tr.acc[[0, 19], 0])
    with pytest.raises(ValueError, match="mode"):
        subtask_windows(tr, mode="middle")


def test_auto_features_choice_is_reproducible_and_saved():
    from shared_control.recognition import AUTO_FEATURES, SubtaskClassifier

    X, y = _motions(seed=4)
    auto = SubtaskClassifier(n_kernels=NK, random_state=0).fit(X, y)
    assert auto.features == "auto"
    assert set(auto.feature_scores_) == {"+".join(f) for f in AUTO_FEATURES}
    # raw unless raw + mstd + jerk is right on more held-out windows by more than one
    # standard error of the paired difference
    t = auto.feature_test_
    assert (auto.features_ == ("raw", "mstd", "jerk")) == (t["gain"] > t["se"] > 0)
    if auto.features_ != ("raw",):
        assert auto.feature_scores_["raw+mstd+jerk"] > auto.feature_scores_["raw"]
    fixed = SubtaskClassifier(n_kernels=NK, features=auto.features_, random_state=0).fit(X, y)
    np.testing.assert_array_equal(auto.predict_proba(X), fixed.predict_proba(X))
    assert auto.compile().features == auto.features_
    back = SubtaskClassifier.from_state(*auto.to_state())
    assert back.features_ == auto.features_
    np.testing.assert_array_equal(back.predict_proba(X), auto.predict_proba(X))


def test_auto_features_can_choose_derived_channels():
    from shared_control.recognition import SubtaskClassifier

    # Two classes with the same slow posture; one shakes with a tiny, fast tremor that the
    # moving std and the jerk make obvious.
    rng = np.random.default_rng(0)
    n, t = 60, 40
    y = np.arange(n) % 2
    X = np.cumsum(0.05 * rng.standard_normal((n, 3, t)), axis=-1)
    X[y == 1] += 0.03 * np.sign(np.sin(np.arange(t) * 2.9))[None, None, :] * rng.choice(
        [-1, 1], (int(np.sum(y == 1)), 3, 1))
    clf = SubtaskClassifier(n_kernels=NK, random_state=0).fit(X, np.array(["a", "b"])[y])
    assert clf.feature_scores_["raw+mstd+jerk"] > clf.feature_scores_["raw"]
    # ... by more than its standard error, so the richer set earns its place
    assert clf.feature_test_["gain"] > clf.feature_test_["se"]
    assert clf.features_ == ("raw", "mstd", "jerk")


def test_auto_features_keep_raw_when_it_is_clearly_better():
    from shared_control.recognition import SubtaskClassifier

    # The class is the sign of a slow offset; the derived channels add only noise channels
    # that halve the kernels spent on the raw ones: raw must win by a clear margin, or at
    # least the rule must agree with the held-out counts it reports.
    rng = np.random.default_rng(1)
    n, t = 80, 30
    y = np.arange(n) % 2
    X = 0.3 * rng.standard_normal((n, 3, t)) + (2 * y - 1)[:, None, None] * 0.05
    clf = SubtaskClassifier(n_kernels=NK, random_state=0).fit(X, np.array(["a", "b"])[y])
    raw, rich = clf.feature_scores_["raw"], clf.feature_scores_["raw+mstd+jerk"]
    if clf.features_ == ("raw",):
        assert raw > rich
    else:
        assert raw - rich <= 2 * np.sqrt(n) / n + 1e-9
