"""Sub-task recognition from accelerometer windows with random convolutional kernels.

Pipeline: optional derived channels per axis (moving standard deviation over 10 frames, jerk),
then aeon's MiniRocket (default) or Rocket transform, then a linear classifier with calibrated
probabilities (standardised features + multinomial logistic regression by default).
"""

from __future__ import annotations

import numpy as np
from aeon.transformations.collection.convolution_based import MiniRocket, Rocket
from scipy.optimize import minimize_scalar
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression, RidgeClassifier
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from shared_control.errors import ModelFormatError, UnknownLabelError
from shared_control.recognition._compiled import FEATURES, CompiledSubtask, derived_channels
from shared_control.recognition._persist import check_params
from shared_control.recognition._validation import check_int, check_panel
from shared_control.state import check_field, check_keys, check_type, nest, unnest

__all__ = ["AUTO_FEATURES", "SubtaskClassifier", "subtask_windows"]

#: The feature sets ``features="auto"`` chooses between (by held-out accuracy on the fit data).
AUTO_FEATURES = (("raw",), ("raw", "mstd", "jerk"))

#: MiniRocket's kernels have length 9: shorter windows cannot be transformed.
MIN_FRAMES = 9

_STATE_VERSION = 1
#: Constructor parameters stored in a state (not ``random_state``: it only draws the kernels
#: in fit; not ``n_jobs``: a run-time choice).
_PARAM_KINDS = {"kernel": str, "n_kernels": int, "features": (tuple, str), "std_frames": int,
                "classifier": str, "C": float}


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def _logits(d: np.ndarray) -> np.ndarray:
    # Ridge decision values -> per-class logits (binary: one column for classes_[1]).
    return np.stack([-d, d], axis=1) if d.ndim == 1 else d


#: Ridge penalties of the exact leave-one-out path.
LOO_ALPHAS = np.logspace(-3, 3, 10)


def _loo_ridge_path(F: np.ndarray, y_idx: np.ndarray, n_classes: int,
                    alphas: np.ndarray) -> tuple[float, np.ndarray]:
    """The penalty with the least leave-one-out squared error, and its LOO decision values.

    Ridge one-vs-rest on ``{-1, 1}`` targets with an unpenalised intercept, as
    ``RidgeClassifierCV``'s generalised cross-validation, on one eigendecomposition of the
    centred Gram matrix for every penalty: the hat matrix is ``1/n + K (K + alpha I)^-1``
    and the LOO prediction of case i is ``(yhat_i - h_ii y_i) / (1 - h_ii)``. Ties go to the
    first penalty.
    """
    n = F.shape[0]
    Y = -np.ones((n, n_classes))
    Y[np.arange(n), y_idx] = 1.0
    if n_classes == 2:
        Y = Y[:, 1:]
    Fc = F - F.mean(axis=0)
    w, V = np.linalg.eigh(Fc @ Fc.T)
    w = np.clip(w, 0.0, None)
    VY = V.T @ Y
    V2 = V * V
    best, best_err, best_d = None, np.inf, None
    for a in np.asarray(alphas, dtype=np.float64):
        shrink = w / (w + a)
        yhat = V @ (shrink[:, None] * VY) + Y.mean(axis=0)
        h = np.clip(V2 @ shrink + 1.0 / n, None, 1.0 - 1e-9)
        d = (yhat - h[:, None] * Y) / (1.0 - h[:, None])
        err = float(np.mean((Y - d) ** 2))
        if err < best_err:
            best, best_err, best_d = float(a), err, d
    return best, (best_d[:, 0] if n_classes == 2 else best_d)


def _loo_ridge_decisions(F: np.ndarray, y_idx: np.ndarray, n_classes: int,
                         alpha: float) -> np.ndarray:
    """Exact leave-one-out decision values of ridge one-vs-rest at one penalty."""
    return _loo_ridge_path(F, y_idx, n_classes, np.array([alpha]))[1]


#: Ridge penalties tried with ``groups`` (the exact leave-one-out path keeps 1e-3..1e3): grouped
#: folds chose up to 1e4 on the twin's overlapping windows.
GROUPED_ALPHAS = np.logspace(-3, 5, 17)


def _grouped_ridge_decisions(F: np.ndarray, y_idx: np.ndarray, n_classes: int,
                             groups: np.ndarray, alphas: np.ndarray) -> np.ndarray:
    """Out-of-group decision values ``(n_alphas, n, n_outputs)`` of ridge one-vs-rest.

    Each group is held out in turn; the ridge (``{-1, 1}`` targets, intercept, penalty
    ``alpha``) is solved on the others in its dual form, one eigendecomposition of the
    centred Gram matrix per fold for every penalty.
    """
    n = F.shape[0]
    Y = -np.ones((n, n_classes))
    Y[np.arange(n), y_idx] = 1.0
    if n_classes == 2:
        Y = Y[:, 1:]
    out = np.zeros((alphas.size, n, Y.shape[1]))
    for g in np.unique(groups):
        test = groups == g
        Ft, Yt = F[~test], Y[~test]
        mu, ymu = Ft.mean(axis=0), Yt.mean(axis=0)
        Fc = Ft - mu
        w, V = np.linalg.eigh(Fc @ Fc.T)
        w = np.clip(w, 0.0, None)
        K = (F[test] - mu) @ Fc.T @ V  # test rows against the training basis
        R = V.T @ (Yt - ymu)
        for i, a in enumerate(alphas):
            out[i, test] = K @ (R / (w + a)[:, None]) + ymu
    return out


def _fit_temperature(logits: np.ndarray, y_idx: np.ndarray) -> float:
    """The softmax temperature minimising a smoothed NLL of held-out (LOO) logits.

    The targets put ``1 - eps`` on the true class, ``eps = 1 / (n + 2)`` spread over the
    others (Laplace's rule: even after ``n`` correct held-out predictions the next one can be
    wrong), so perfectly separated training data does not drive the temperature to zero.
    """
    n, k = logits.shape
    eps = 1.0 / (n + 2)
    target = np.full((n, k), eps / max(k - 1, 1))
    target[np.arange(n), y_idx] = 1.0 - eps

    def loss(log_t):
        p = _softmax(logits / np.exp(log_t))
        return -np.mean(np.sum(target * np.log(np.clip(p, 1e-300, None)), axis=1))

    res = minimize_scalar(loss, bounds=(np.log(1e-3), np.log(1e3)), method="bounded")
    return float(np.exp(res.x))


class SubtaskClassifier(ClassifierMixin, BaseEstimator):
    """Sub-task classifier of accelerometer windows ``(n_cases, n_axes, n_frames)``.

    Parameters
    ----------
    kernel : {"minirocket", "rocket"}, default="minirocket"
        The random-kernel transform (aeon). The paper used Rocket.
    n_kernels : int, default=10_000
        Number of kernels (MiniRocket rounds it down to a multiple of 84).
    features : "auto" or tuple of {"raw", "mstd", "jerk"}, default="auto"
        Channel groups fed to the transform (see :func:`derived_channels`). ``"auto"``
        chooses between raw channels and raw + moving std + jerk (:data:`AUTO_FEATURES`) on
        the fitting data alone: each set gets its own kernels and ridge, scored window by
        window by the exact leave-one-out ridge; raw + mstd + jerk is taken only when it
        classifies more held-out windows right than raw by more than one standard error of
        the paired difference (``feature_test_``); otherwise the simpler raw set stays.
        Costs one extra fit.
    std_frames : int, default=10
        Width of the moving standard deviation (frames).
    classifier : {"ridge", "logistic"}, default="ridge"
        ``ridge``: standardised features + ``RidgeClassifier`` at the penalty (1e-3..1e3,
        :data:`LOO_ALPHAS`) of least leave-one-out squared error, probabilities
        ``softmax(decision / T)`` with the temperature ``T`` fitted on the exact
        leave-one-out decision values of the training set (so they are calibrated on held-out
        predictions, not on the over-fitted training ones). ``logistic``: standardised
        features + multinomial logistic regression (slower; probabilities from the model).
    C : float, default=1.0
        Inverse regularisation of the logistic regression.
    random_state : None or int
        Seeds the kernels; the fit is deterministic for a fixed integer.
    n_jobs : int, default=1
        Threads of the transform.

    Attributes
    ----------
    classes_ : ndarray of labels
    n_channels_ : int
        Input channels (axes) seen in ``fit``.
    transformer_ : aeon MiniRocket or Rocket
    scaler_ : StandardScaler
    estimator_ : the linear classifier
    temperature_ : float
        Softmax temperature of the ridge probabilities (1.0 for logistic).
    features_ : tuple of str
        The feature set in use (the chosen one for ``features="auto"``).
    feature_scores_ : dict
        Leave-one-out accuracy of each candidate feature set (``"raw+mstd+jerk"``...).
    feature_test_ : dict
        With ``"auto"``: ``gain``, the held-out training windows the richer set got right
        beyond raw (its wins minus its losses), and ``se``, one standard error of that paired
        difference; the richer set is chosen when ``gain > se`` (zeros for a fixed set).
    """

    def __init__(self, kernel: str = "minirocket", n_kernels: int = 10_000,
                 features: str | tuple[str, ...] = "auto", std_frames: int = 10,
                 classifier: str = "ridge", C: float = 1.0, random_state=None,
                 n_jobs: int = 1) -> None:
        self.kernel = kernel
        self.n_kernels = n_kernels
        self.features = features
        self.std_frames = std_frames
        self.classifier = classifier
        self.C = C
        self.random_state = random_state
        self.n_jobs = n_jobs

    def _check_params(self) -> tuple[tuple[str, ...], ...]:
        # The candidate feature sets (one unless features="auto").
        if self.kernel not in ("minirocket", "rocket"):
            raise ValueError(f"kernel must be 'minirocket' or 'rocket', got {self.kernel!r}")
        if self.classifier not in ("logistic", "ridge"):
            raise ValueError(f"classifier must be 'logistic' or 'ridge', got {self.classifier!r}")
        check_int(self.n_kernels, "n_kernels", 84 if self.kernel == "minirocket" else 1)
        check_int(self.std_frames, "std_frames", 2)
        check_int(self.n_jobs, "n_jobs", 1)
        if isinstance(self.features, str) and self.features == "auto":
            return AUTO_FEATURES
        feats = (self.features,) if isinstance(self.features, str) else tuple(self.features)
        if not feats:
            raise ValueError("features must name at least one channel group")
        for f in feats:
            if f not in FEATURES:
                raise ValueError(f"unknown feature {f!r}; choose from {FEATURES} or 'auto'")
        if len(set(feats)) != len(feats):
            raise ValueError(f"features has repeats: {feats}")
        if not (isinstance(self.C, float | int) and self.C > 0):
            raise ValueError(f"C must be a positive number, got {self.C!r}")
        return (feats,)

    def _make_transformer(self):
        seed = self.random_state
        if seed is not None and not isinstance(seed, int | np.integer):
            raise ValueError("random_state must be None or an integer (aeon seeds numba with it)")
        if self.kernel == "minirocket":
            return MiniRocket(n_kernels=int(self.n_kernels), n_jobs=int(self.n_jobs),
                              random_state=seed)

        return Rocket(n_kernels=int(self.n_kernels), n_jobs=int(self.n_jobs), random_state=seed)

    def _fit_features(self, X: np.ndarray, y: np.ndarray, feats: tuple[str, ...],
                      groups: np.ndarray | None = None):
        """Kernels, scaler and ridge on one feature set, and its held-out score.

        Held out means exact leave-one-out, or leave-one-group-out with ``groups``.
        Returns ``(feats, transformer, scaler, ridge, temperature, correct)``, ``correct``
        telling which training windows the held-out ridge classifies right.
        """
        Z = derived_channels(X, feats, int(self.std_frames))
        transformer = self._make_transformer()
        F = np.asarray(transformer.fit_transform(Z), dtype=np.float64)
        scaler = StandardScaler().fit(F)
        Fs = scaler.transform(F)
        classes = np.unique(y)
        y_idx = np.searchsorted(classes, y)
        if groups is None:
            alpha, d = _loo_ridge_path(Fs, y_idx, len(classes), LOO_ALPHAS)
            ridge = RidgeClassifier(alpha=alpha).fit(Fs, y)
            logits = _logits(d)
        else:
            d = _grouped_ridge_decisions(Fs, y_idx, len(classes), groups, GROUPED_ALPHAS)
            hits = [np.mean(np.argmax(_logits(di[:, 0] if di.shape[1] == 1 else di), axis=1)
                            == y_idx) for di in d]
            # The largest penalty among the most accurate: overlapping windows favour
            # under-regularised fits, and the held-out groups are few.
            best = int(np.flatnonzero(np.isclose(hits, np.max(hits)))[-1])
            ridge = RidgeClassifier(alpha=float(GROUPED_ALPHAS[best])).fit(Fs, y)
            logits = _logits(d[best][:, 0] if d.shape[2] == 1 else d[best])
        temp = _fit_temperature(logits, y_idx)
        return feats, transformer, scaler, ridge, temp, np.argmax(logits, axis=1) == y_idx

    def _features(self, X: np.ndarray) -> np.ndarray:
        Z = derived_channels(X, self.features_, int(self.std_frames))
        return np.asarray(self.transformer_.transform(Z), dtype=np.float64)

    def fit(self, X, y, groups=None) -> SubtaskClassifier:
        """Draw the kernels on ``X`` and fit the linear classifier.

        Parameters
        ----------
        X : (n_cases, n_axes, n_frames) float, n_frames >= 9
        y : (n_cases,) sub-task labels (at least two distinct)
        groups : (n_cases,) array_like, optional
            Which recording (trial) each window comes from. Windows cut from one recording
            overlap and leave-one-out scores them on their own neighbours; with ``groups``
            the ridge penalty (:data:`GROUPED_ALPHAS`), the temperature and the ``"auto"``
            feature set are chosen on leave-one-group-out predictions instead (at least two
            groups; one group falls back to leave-one-out).
        """
        candidates = self._check_params()
        X = check_panel(X, "X", None, MIN_FRAMES)
        y = np.asarray(y)
        if y.ndim != 1 or y.shape[0] != X.shape[0]:
            raise ValueError(f"y must be 1-D with {X.shape[0]} labels, got shape {y.shape}")
        classes = np.unique(y)
        if classes.size < 2:
            raise ValueError(f"need at least two sub-task labels to fit, got {list(classes)}")
        if groups is not None:
            groups = np.asarray(groups)
            if groups.shape != y.shape:
                raise ValueError(f"groups must be 1-D with {y.shape[0]} entries, got shape "
                                 f"{groups.shape}")
            if np.unique(groups).size < 2:
                groups = None
        self.n_channels_ = X.shape[1]
        self.n_frames_ = X.shape[2]
        self.feature_scores_ = {}
        fits = [self._fit_features(X, y, feats, groups) for feats in candidates]
        for f in fits:
            self.feature_scores_["+".join(f[0])] = float(np.mean(f[-1]))
        # The simplest set (first) unless a richer one is right on more held-out windows by
        # more than one standard error of the paired difference (sign-test scale): the richer
        # set has more to fit, so it must earn its place.
        best = fits[0]
        self.feature_test_ = {"gain": 0, "se": 0.0}
        for f in fits[1:]:
            a, b = f[-1], best[-1]
            gain = int(np.sum(a & ~b)) - int(np.sum(b & ~a))
            se = float(np.sqrt(max(int(np.sum(a != b)), 1)))
            self.feature_test_ = {"gain": gain, "se": se}
            if gain > se:
                best = f
        self.features_, self.transformer_, self.scaler_, self.estimator_, self.temperature_, _ = \
            best
        if self.classifier == "logistic":
            Fs = self.scaler_.transform(self._features(X))
            self.estimator_ = LogisticRegression(C=float(self.C), max_iter=2000).fit(Fs, y)
            self.temperature_ = 1.0
        self.classes_ = self.estimator_.classes_
        self.compiled_ = self._compile(self.classes_) if self.kernel == "minirocket" else None
        return self

    def _prep(self, X) -> np.ndarray:
        check_is_fitted(self, "classes_")
        return check_panel(X, "X", self.n_channels_, MIN_FRAMES)

    def decision_function(self, X) -> np.ndarray:
        """Linear scores ``(n_cases, n_classes)`` (``(n_cases,)`` for two classes)."""
        X = self._prep(X)
        if self.compiled_ is not None:
            d = self.compiled_.decision(X, int(self.n_jobs))
            return d[:, 0] if d.shape[1] == 1 else d
        return self.estimator_.decision_function(self.scaler_.transform(self._features(X)))

    def predict_proba(self, X) -> np.ndarray:
        """Sub-task probabilities ``(n_cases, n_classes)``, columns ordered by ``classes_``."""
        X = self._prep(X)
        if self.compiled_ is not None:
            return self.compiled_.class_proba(X, int(self.n_jobs))
        Fs = self.scaler_.transform(self._features(X))
        if self.classifier == "logistic":
            return self.estimator_.predict_proba(Fs)
        return _softmax(_logits(self.estimator_.decision_function(Fs)) / self.temperature_)

    # ---------------------------------------------------------------- run-time form and state
    def _compile(self, labels) -> CompiledSubtask:
        feats = self.features_
        est = self.estimator_
        return CompiledSubtask(
            labels, self.classes_.tolist(), self.transformer_.parameters, self.scaler_.mean_,
            self.scaler_.scale_, np.atleast_2d(est.coef_), np.atleast_1d(est.intercept_),
            features=feats, std_frames=int(self.std_frames), kind=self.classifier,
            temperature=float(self.temperature_), n_axes=int(self.n_channels_))

    def compile(self, labels=None) -> CompiledSubtask:
        """The run-time form: kernel arrays and the linear map, without per-call overhead.

        Parameters
        ----------
        labels : sequence, optional
            Output columns of :meth:`CompiledSubtask.predict_proba` (e.g. every sub-task of
            the ADL in profile order; labels never seen in fit get probability 0). Default
            ``classes_``.

        Raises
        ------
        ValueError
            For a Rocket classifier (only MiniRocket compiles).
        UnknownLabelError
            When ``labels`` misses one of ``classes_``.
        """
        check_is_fitted(self, "classes_")
        if self.compiled_ is None:
            raise ValueError("only a MiniRocket SubtaskClassifier compiles (kernel='rocket')")
        if labels is None:
            return self.compiled_
        labels = list(labels)
        if len(set(labels)) != len(labels):
            raise ValueError(f"labels has repeats: {labels}")
        c = self.compiled_
        return CompiledSubtask(labels, c.classes, c.parameters, c.mean, c.scale, c.coef,
                               c.intercept, features=c.features, std_frames=c.std_frames,
                               kind=c.kind, temperature=c.temperature, n_axes=c.n_axes)

    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The fitted classifier as JSON-able metadata and arrays (MiniRocket only).

        The state is the constructor parameters (but ``random_state`` and ``n_jobs``), the
        window length seen in fit and the nested :class:`CompiledSubtask` state; a restored
        classifier predicts through its compiled form (``transformer_``, ``scaler_`` and
        ``estimator_`` exist only after ``fit``).

        Raises
        ------
        ValueError
            For a Rocket classifier.
        """
        c = self.compile()
        meta = {"type": "SubtaskClassifier", "version": _STATE_VERSION,
                "params": {k: (list(v) if isinstance(v, tuple) else v)
                           for k in _PARAM_KINDS for v in [getattr(self, k)]},
                "n_frames": int(self.n_frames_)}
        m, arrays = nest("compiled", *c.to_state())
        meta.update(m)
        return meta, arrays

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray]) -> SubtaskClassifier:
        """Rebuild a fitted classifier from :meth:`to_state` output, checking every field.

        Raises
        ------
        ModelFormatError
            Naming the field or array at fault.
        """
        check_type(meta, "SubtaskClassifier", (_STATE_VERSION,))
        check_keys(meta, ("params", "n_frames", "compiled"))
        params = check_field(meta, "params", dict)
        if isinstance(params.get("features"), list):
            params = {**params, "features": tuple(params["features"])}
        clf = check_params({"params": params}, cls, _PARAM_KINDS)
        if clf.kernel != "minirocket":
            raise ModelFormatError("state field 'params': only kernel='minirocket' is stored")
        compiled = CompiledSubtask.from_state(*unnest("compiled", meta, arrays))
        n_frames = check_field(meta, "n_frames", int, low=compiled.min_frames, high=10**7)
        if compiled.kind != clf.classifier or list(compiled.labels) != list(compiled.classes):
            raise ModelFormatError("state field 'compiled': linear model kind or labels differ "
                                   "from the classifier's")
        if tuple(compiled.features) not in clf._check_params() or \
                compiled.std_frames != clf.std_frames:
            raise ModelFormatError("state field 'compiled/features': differs from the "
                                   "classifier's parameters")
        classes = np.asarray(compiled.classes)
        if not np.all(classes[:-1] < classes[1:]):
            raise ModelFormatError("state field 'compiled/classes': labels must be sorted")
        clf.classes_ = classes
        clf.n_channels_ = compiled.n_axes
        clf.n_frames_ = n_frames
        clf.temperature_ = compiled.temperature
        clf.compiled_ = compiled
        clf.features_ = tuple(compiled.features)
        return clf

    def predict(self, X) -> np.ndarray:
        """Most probable sub-task of each window."""
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def score_labels(self, X, y) -> float:
        """Accuracy on ``(X, y)``; labels never seen in fit raise :class:`UnknownLabelError`."""
        y = np.asarray(y)
        unknown = sorted({str(v) for v in y if v not in set(self.classes_.tolist())})
        if unknown:
            raise UnknownLabelError(f"labels not seen in fit: {unknown}")
        return float(np.mean(self.predict(X) == y))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        tags.input_tags.two_d_array = False
        tags.non_deterministic = self.random_state is None
        return tags


def subtask_windows(trial, window_frames: int = 100, mode: str = "segment",
                    ) -> tuple[np.ndarray, np.ndarray]:
    """One accelerometer window per segment of a trial, labelled with the segment's sub-task.

    Parameters
    ----------
    trial : shared_control.data.Trial
    window_frames : int
        Frames per window (100 = 5 s at 20 Hz, the paper's).
    mode : {"segment", "end"}
        ``"segment"`` (default, the paper's "full window of each training example"): the
        segment's own frames linearly resampled to ``window_frames``. ``"end"``: the
        ``window_frames`` frames ending at the segment's end (``stop - window_frames .. stop``,
        padded at the front by repeating the first frame near the trial start), i.e. what a
        controller sees when the sub-task has just ended.

    Returns
    -------
    X : (n_segments, n_axes, window_frames) float64
    y : (n_segments,) str
    """
    W = check_int(window_frames, "window_frames", MIN_FRAMES)
    if mode not in ("segment", "end"):
        raise ValueError(f"mode must be 'segment' or 'end', got {mode!r}")
    acc = np.asarray(trial.acc, dtype=np.float64)
    xs, ys = [], []
    for s in trial.segments():
        if mode == "segment":
            seg = acc[s.start : s.stop]
            src = np.linspace(0.0, seg.shape[0] - 1, W)
            grid = np.arange(seg.shape[0])
            w = np.stack([np.interp(src, grid, seg[:, k]) for k in range(seg.shape[1])], axis=1)
        else:
            lo = s.stop - W
            if lo >= 0:
                w = acc[lo : s.stop]
            else:
                w = np.concatenate([np.repeat(acc[:1], -lo, axis=0), acc[: s.stop]])
        xs.append(w.T)
        ys.append(s.label)
    return np.stack(xs), np.array(ys)
