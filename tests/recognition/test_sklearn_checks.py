"""scikit-learn's estimator checks on HDCClassifier through a 2-D adapter.

The checks generate 2-D data, so the adapter treats each row ``(n_features,)`` as a window of
one frame over ``n_features`` channels (``ngram=1``). Checks expected to fail are listed in
``EXPECTED_FAILED`` (and in docs/recognition.md), with the reason.
"""

from __future__ import annotations

import numpy as np
from sklearn.utils.estimator_checks import parametrize_with_checks
from sklearn.utils.validation import check_array, check_is_fitted, validate_data

from shared_control.recognition import HDCClassifier


class HDC2D(HDCClassifier):
    """HDCClassifier on 2-D input: ``(n_samples, n_features)`` -> one frame per sample."""

    def _to3d(self, X, reset):
        if not reset:
            check_is_fitted(self, "memory_")
        X = validate_data(self, X, reset=reset, ensure_min_samples=1)
        return check_array(X)[:, :, None]

    def fit(self, X, y):
        X3 = self._to3d(X, reset=True)
        super().fit(X3, y)
        self.n_features_in_ = X3.shape[1]
        return self

    def partial_fit(self, X, y, classes=None):
        X3 = self._to3d(X, reset=not hasattr(self, "memory_"))
        return super().partial_fit(X3, y, classes)

    def encode(self, X):
        return super().encode(self._to3d(X, reset=False))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = False
        tags.input_tags.two_d_array = True
        return tags


# With the level encoder every generated check passes. (Sample-weight checks are not
# generated: fit has no sample_weight, every example weighs the same in a prototype.) The
# value-weighted encoder is blind to a gain common to all features (the sign of a weighted sum
# does not change when every weight doubles), so sklearn's 2-feature blobs, whose classes
# differ mostly in overall magnitude, are beyond it: the one expected failure.
EXPECTED_FAILED: dict[str, dict[str, str]] = {
    "level": {},
    "weighted": {"check_classifiers_train": "the weighted encoder is blind to a common gain: "
                 "2-feature blobs that differ in magnitude are not separable by it"},
}


@parametrize_with_checks(
    [HDC2D(dim=256, ngram=1, encoder="level", random_state=0),
     HDC2D(dim=256, ngram=1, encoder="weighted", random_state=0)],
    expected_failed_checks=lambda est: EXPECTED_FAILED[est.encoder],
)
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_adapter_really_classifies():
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(0, 1, (30, 5)), rng.normal(3, 1, (30, 5))])
    y = np.repeat([0, 1], 30)
    clf = HDC2D(dim=1024, ngram=1, encoder="level", random_state=0).fit(X, y)
    assert clf.score(X, y) > 0.9
    # the same blobs differ in magnitude only: the weighted encoder needs a strong anchor
    assert HDC2D(dim=1024, ngram=1, anchor=0.0, random_state=0).fit(X, y).score(X, y) < 0.6
    assert HDC2D(dim=1024, ngram=1, anchor=0.5, random_state=0).fit(X, y).score(X, y) > 0.9
