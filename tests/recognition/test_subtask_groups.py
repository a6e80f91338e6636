"""SubtaskClassifier.fit(groups=): penalty and temperature chosen on held-out groups."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import RidgeClassifier

from shared_control.recognition import SubtaskClassifier
from shared_control.recognition._subtask import _grouped_ridge_decisions


@pytest.mark.parametrize("n_classes", [2, 4])
def test_grouped_decisions_are_ridge_fitted_without_the_group(n_classes):
    rng = np.random.default_rng(0)
    F = rng.normal(size=(60, 30))
    y = np.arange(60) % n_classes
    g = np.repeat(np.arange(4), 15)
    alphas = np.array([0.1, 10.0])
    d = _grouped_ridge_decisions(F, y, n_classes, g, alphas)
    for i, a in enumerate(alphas):
        for k in range(4):
            ref = RidgeClassifier(alpha=a).fit(F[g != k], y[g != k]).decision_function(F[g == k])
            ref = ref[:, None] if ref.ndim == 1 else ref
            assert np.allclose(d[i, g == k], ref, atol=1e-9)


def test_fit_with_groups_and_fallbacks():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(48, 3, 30))
    y = np.repeat(["a", "b", "c"], 16)
    X[y == "b", 0] += np.sin(np.arange(30))
    X[y == "c", 1] += 1.0
    g = np.tile(np.arange(4), 12)
    clf = SubtaskClassifier(n_kernels=168, features=("raw",), random_state=0).fit(X, y, g)
    assert clf.temperature_ > 0 and np.mean(clf.predict(X) == y) > 0.9
    # One group cannot hold anything out: the exact leave-one-out path is used.
    one = SubtaskClassifier(n_kernels=168, features=("raw",), random_state=0).fit(
        X, y, np.zeros(48))
    loo = SubtaskClassifier(n_kernels=168, features=("raw",), random_state=0).fit(X, y)
    assert np.array_equal(one.predict_proba(X), loo.predict_proba(X))
    with pytest.raises(ValueError, match="groups"):
        SubtaskClassifier(n_kernels=168, random_state=0).fit(X, y, g[:-1])
