"""Has a new sub-task just begun? Gradient-boosted trees on 18 cheap window features.

The sub-task classifiers say *which* sub-task the hand is in; the streaming controller also
wants to know *when* one ends, early and for little compute, so that it can re-plan at the
boundary instead of a few hundred milliseconds later. :class:`BoundaryDetector` reads the last
:data:`BOUNDARY_FEATURE_FRAMES` frames (1.5 s at 20 frames/s) of a multichannel window

- channels 0-2: the accelerometer (g),
- channels ``3 .. 3 + n_emg - 1``: the EMG MAV of every electrode (mV for the twin),
- the last channel: the code of the hand's force state (only its changes count),

summarises them with :func:`boundary_features` (movement onset, posture and muscle shifts,
force-state changes) and scores them with scikit-learn's ``GradientBoostingClassifier``. After
fitting, the trees are copied out into plain arrays and the scikit-learn object is dropped: the
run-time model is a few index look-ups per tree, it saves as plain numeric arrays and needs no
pickle to load.
"""

from __future__ import annotations

from functools import lru_cache
from numbers import Integral, Real

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import expit
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted

from shared_control.errors import ModelFormatError
from shared_control.recognition._validation import check_panel
from shared_control.state import check_array, check_field, check_keys, check_type

__all__ = ["BOUNDARY_FEATURE_FRAMES", "BoundaryDetector", "boundary_features"]

#: Trailing frames read by :func:`boundary_features` (1.5 s at 20 frames/s).
BOUNDARY_FEATURE_FRAMES = 30
#: Number of columns of :func:`boundary_features`.
_N_FEATURES = 18

_STATE_VERSION = 1
_FLOOR = 1e-4  # smallest MAV before the logarithm (mV): silent electrodes stay finite
_MAX_ESTIMATORS = 10_000
_MAX_DEPTH = 10  # 2047 nodes per tree: deeper trees would only memorise the windows
_MAX_EMG = 100_000
# Rows evaluated together are capped so that the node comparisons of one chunk stay small.
_CHUNK_ELEMENTS = 1 << 20


def _range_weights(n: int, ranges: list[tuple[int, int]]) -> np.ndarray:
    """``(n, len(ranges))`` averaging weights over frame ranges ``[a, b)`` counted from the end."""
    w = np.zeros((n, len(ranges)))
    for k, (a, b) in enumerate(ranges):
        w[n + a:n + b, k] = 1.0 / (b - a)
    return w


# Every accelerometer and EMG mean lies in the last 20 frames, so all the contrasts are one
# matrix product. Rows: last 3 - [-20, -8), last 6 - [-20, -8), last 3 - [-10, -4),
# last 3 - [-12, -4) twice (the copy becomes |D|).
_M = _range_weights(20, [(-3, 0), (-6, 0), (-20, -8), (-10, -4), (-12, -4)])
_CONTRAST_W = np.stack([_M[:, 0] - _M[:, 2], _M[:, 1] - _M[:, 2], _M[:, 0] - _M[:, 3],
                        _M[:, 0] - _M[:, 4], _M[:, 0] - _M[:, 4]])
del _M
# Jerk has one value per frame pair: the 29 pairs end at frames -29 .. -1 (frame -30 has no
# predecessor inside the window). Columns: last 2, last 4, last 8, [-30, -8).
_JERK_W = _range_weights(BOUNDARY_FEATURE_FRAMES - 1, [(-2, 0), (-4, 0), (-8, 0), (-29, -8)])
# Force-state changes over the last 8 pairs: columns last 3, last 8.
_FORCE_W = _range_weights(8, [(-3, 0), (-8, 0)])
for _w in (_CONTRAST_W, _JERK_W, _FORCE_W):
    _w.flags.writeable = False
del _w


@lru_cache(maxsize=16)
def _channel_weights(n_emg: int) -> np.ndarray:
    """``(2, 3 + n_emg)``: sum over the accelerometer axes, mean over the EMG channels.

    A matrix product reduces faster than a numpy reduction on the tiny arrays of one window.
    """
    w = np.zeros((2, 3 + n_emg))
    w[0, :3] = 1.0
    w[1, 3:] = 1.0 / n_emg
    w.flags.writeable = False
    return w


def _features(X: np.ndarray) -> np.ndarray:
    """:func:`boundary_features` of an already checked float64 panel.

    Written for the single-window run-time path, where each numpy call costs about a
    microsecond whatever its size: few calls, reductions as matrix products.
    """
    n, c = X.shape[0], X.shape[1]
    W = X[:, :, -BOUNDARY_FEATURE_FRAMES:]
    out = np.empty((n, _N_FEATURES))

    acc = W[:, :3]
    da = acc[:, :, 1:] - acc[:, :, :-1]
    da *= da
    out[:, 0:4] = np.sqrt(da[:, 0] + da[:, 1] + da[:, 2]) @ _JERK_W

    # Accelerometer and log-MAV share the rows of one array, so one product gives every
    # contrast of both: G[:, k, ch] is contrast k (rows of _CONTRAST_W) of channel ch.
    Y = np.empty((n, c - 1, 20))
    Y[:, :3] = W[:, :3, -20:]
    L = Y[:, 3:]
    np.maximum(W[:, 3:c - 1, -20:], _FLOOR, out=L)
    np.log(L, out=L)
    G = _CONTRAST_W @ Y.swapaxes(1, 2)
    out[:, 10:13] = G[:, 2, :3]
    np.abs(G[:, 2, :3], out=out[:, 13:16])
    np.square(G[:, :2], out=G[:, :2])
    np.abs(G[:, 4], out=G[:, 4])
    # S[:, 0, k] sums contrast k over the axes, S[:, 1, k] averages it over the EMG channels
    S = _channel_weights(c - 4) @ G.swapaxes(1, 2)
    out[:, 4:8] = np.sqrt(S[:, :, :2]).reshape(n, 4)
    out[:, 16:18] = S[:, 1, 3:]

    code = W[:, -1]
    out[:, 8:10] = (code[:, -8:] != code[:, -9:-1]) @ _FORCE_W
    return out


def _check_windows(X: ArrayLike, n_emg: int | None) -> np.ndarray:
    n_channels = None if n_emg is None else n_emg + 4
    X = check_panel(X, "X", n_channels, BOUNDARY_FEATURE_FRAMES)
    if X.shape[1] < 5:
        raise ValueError(
            f"X has {X.shape[1]} channels, need 3 accelerometer axes, at least one EMG channel "
            "and the force-state code (at least 5)"
        )
    return X


def boundary_features(X: ArrayLike) -> np.ndarray:
    """The 18 sub-task-boundary features of windows ``(n_cases, 3 + n_emg + 1, n_frames)``.

    Only the last :data:`BOUNDARY_FEATURE_FRAMES` (30) frames are read. Frame -1 is the newest;
    "over [-a, -b)" means frames -a up to but excluding -b. With ``acc`` the accelerometer (g),
    ``L = log(max(MAV, 1e-4))`` the log EMG (log mV) and ``code`` the force-state code:

    - 0-3: mean jerk ``|acc[f] - acc[f-1]|`` (g per frame) over the last 2, 4 and 8 frames
      and over [-30, -8) (21 values: frame -30 has no predecessor in the window);
    - 4-5: ``|mean acc over the last w - mean acc over [-20, -8)|`` (g) for w = 3, 6;
    - 6-7: ``|mean L over the last w - mean L over [-20, -8)| / sqrt(n_emg)`` for w = 3, 6;
    - 8-9: share of frames ``f`` with ``code[f] != code[f-1]`` among the last 3 and last 8;
    - 10-12: ``d = mean acc over the last 3 - mean acc over [-10, -4)`` per axis (g);
      13-15: ``|d|``;
    - 16-17: ``D = mean L over the last 3 - mean L over [-12, -4)`` per EMG channel: the mean
      of ``D`` and the mean of ``|D|`` over the channels.

    Parameters
    ----------
    X : array-like of shape (n_cases, 3 + n_emg + 1, n_frames)
        ``n_emg >= 1`` and ``n_frames >= 30``; finite numbers.

    Returns
    -------
    ndarray of shape (n_cases, 18), float64

    Raises
    ------
    ValueError
        For a panel that is not 3-D, has fewer than 5 channels or 30 frames, or holds NaN.
    """
    return _features(_check_windows(X, None))


def _check_binary(y: ArrayLike, n: int) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 1 or y.shape[0] != n:
        raise ValueError(f"y must be 1-D with {n} labels, got shape {y.shape}")
    if y.dtype != bool:
        if y.dtype.kind not in "iuf" or not np.all((y == 0) | (y == 1)):
            raise ValueError("y must hold binary labels: bool, or the numbers 0 and 1")
        y = y == 1
    if y.all() or not y.any():
        raise ValueError("y has only one class: need boundary and non-boundary windows to fit")
    return y


def _tree_depth(left: np.ndarray, right: np.ndarray) -> int:
    """Longest root-to-leaf path of padded trees whose children follow their parents."""
    max_nodes = left.shape[1]
    trees = np.arange(left.shape[0])
    nodes = np.zeros(left.shape[0], dtype=np.intp)
    depth = 0
    # Children always have larger indices, so the frontier dies out within max_nodes levels;
    # de-duplicating it keeps shared children (a graph, not a tree) from multiplying it.
    while True:
        inner = left[trees, nodes] >= 0
        if not inner.any():
            return depth
        t, k = trees[inner], nodes[inner]
        flat = np.unique(np.concatenate([t * max_nodes + left[t, k],
                                         t * max_nodes + right[t, k]]))
        trees, nodes = flat // max_nodes, flat % max_nodes
        depth += 1


class BoundaryDetector(ClassifierMixin, BaseEstimator):
    """Whether a new sub-task began within the last few frames of each window.

    Windows are ``(n_cases, 3 + n_emg + 1, n_frames)`` at 20 frames/s, laid out as described
    in :func:`boundary_features`; only their last 30 frames are read.

    Parameters
    ----------
    n_estimators : int, default=100
        Boosting stages (one regression tree each), in [1, 10000].
    max_depth : int, default=3
        Depth of every tree, in [1, 10].
    learning_rate : float, default=0.1
        Shrinkage of every tree, in (0, 1].
    subsample : float, default=0.8
        Share of the training windows each tree sees, in (0, 1].
    random_state : int, RandomState or None, default=None
        Draws the integer seed of the boosting (``check_random_state(random_state).randint(
        2**31 - 1)``). Saved states keep an int or ``None``; a ``RandomState`` is saved as
        ``None``.

    Attributes
    ----------
    classes_ : ndarray ``[False, True]``
    n_emg_channels_ : int
    prior_ : float
        Share of boundary windows among the training windows.
    feature_ : (n_trees, max_nodes) intp
        Feature split on at every node; -1 for leaves (and for padding after the last node).
    threshold_ : (n_trees, max_nodes) float64
        A window goes left where ``feature <= threshold`` (features compared in float32, as
        scikit-learn does, so that the splits agree exactly).
    left_, right_ : (n_trees, max_nodes) intp
        Child nodes; -1 at leaves.
    value_ : (n_trees, max_nodes) float64
        Log-odds added by each leaf (already multiplied by ``learning_rate``).
    init_ : float
        Log-odds before the first tree.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.random((40, 6, 30))
    >>> y = np.arange(40) % 2 == 0
    >>> X[y, 0, -3:] += 2.0  # boundaries move the hand
    >>> det = BoundaryDetector(n_estimators=20, random_state=0).fit(X, y)
    >>> bool(det.predict(X[:2])[0]), round(det.boundary_proba(X[0]), 1) > 0.5
    (True, True)
    """

    def __init__(self, n_estimators: int = 100, max_depth: int = 3, learning_rate: float = 0.1,
                 subsample: float = 0.8, random_state=None) -> None:
        self.n_estimators = n_estimators
        self.max_depth = max_depth
        self.learning_rate = learning_rate
        self.subsample = subsample
        self.random_state = random_state

    def _check_params(self) -> None:
        for name, high in (("n_estimators", _MAX_ESTIMATORS), ("max_depth", _MAX_DEPTH)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, Integral) or not 1 <= v <= high:
                raise ValueError(f"{name} must be an integer in [1, {high}], got {v!r}")
        for name in ("learning_rate", "subsample"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, Real) or not 0.0 < float(v) <= 1.0:
                raise ValueError(f"{name} must be a number in (0, 1], got {v!r}")

    # ------------------------------------------------------------------------------ fitting
    def fit(self, X: ArrayLike, y: ArrayLike) -> BoundaryDetector:
        """Fit on windows ``X`` (n_cases, 3 + n_emg + 1, n_frames) and labels ``y`` (n_cases,).

        Parameters
        ----------
        X : array-like of shape (n_cases, 3 + n_emg + 1, n_frames)
        y : array-like of shape (n_cases,)
            True (or 1) where a sub-task began within the window's last frames.

        Raises
        ------
        ValueError
            Bad parameters, windows or labels (not binary, a length mismatch, one class only).
        """
        from sklearn.ensemble import GradientBoostingClassifier

        self._check_params()
        X = _check_windows(X, None)
        F = _features(X)
        y = _check_binary(y, F.shape[0])
        seed = int(check_random_state(self.random_state).randint(np.iinfo(np.int32).max))
        gbc = GradientBoostingClassifier(
            loss="log_loss", n_estimators=int(self.n_estimators), max_depth=int(self.max_depth),
            learning_rate=float(self.learning_rate), subsample=float(self.subsample),
            random_state=seed,
        ).fit(F, y)
        trees = [est.tree_ for est in gbc.estimators_[:, 0]]
        shape = (len(trees), max(t.node_count for t in trees))
        feature = np.full(shape, -1, dtype=np.intp)
        threshold = np.zeros(shape)
        left = np.full(shape, -1, dtype=np.intp)
        right = np.full(shape, -1, dtype=np.intp)
        value = np.zeros(shape)
        for i, t in enumerate(trees):
            k = t.node_count
            leaf = t.children_left == -1
            feature[i, :k] = np.where(leaf, -1, t.feature)
            threshold[i, :k] = np.where(leaf, 0.0, t.threshold)
            left[i, :k] = t.children_left
            right[i, :k] = t.children_right
            value[i, :k] = t.value[:, 0, 0] * float(self.learning_rate)
        self.classes_ = np.array([False, True])
        self.n_emg_channels_ = X.shape[1] - 4
        self.prior_ = float(y.mean())
        self.feature_, self.threshold_ = feature, threshold
        self.left_, self.right_, self.value_ = left, right, value
        self.init_ = 0.0
        self._compile()
        # sklearn's starting log-odds is read off its own output, not recomputed from the prior,
        # so any change in how it initialises still leaves the two decision functions equal.
        self.init_ = float(gbc.decision_function(F[:1])[0] - self._tree_sum(F[:1])[0])
        return self

    def _compile(self) -> None:
        """Flat look-up tables of the trees (node ``k`` of tree ``t`` is ``t * max_nodes + k``).

        Leaves are their own children, so every window can take the same number of steps.
        """
        n_trees, max_nodes = self.feature_.shape
        leaf = self.left_ < 0
        base = (np.arange(n_trees, dtype=np.intp) * max_nodes)[:, None]
        own = np.arange(max_nodes, dtype=np.intp)[None, :]
        self._split_feature = np.where(leaf, 0, self.feature_).ravel()
        # sklearn compares float32 features with float64 thresholds; for a float32 x,
        # x <= t exactly when x <= (the largest float32 not above t), a cheaper comparison
        with np.errstate(over="ignore"):
            t32 = self.threshold_.ravel().astype(np.float32)
        above = t32.astype(np.float64) > self.threshold_.ravel()
        t32[above] = np.nextafter(t32[above], np.float32(-np.inf))
        self._split_threshold = t32
        self._left_node = (np.where(leaf, own, self.left_) + base).ravel()
        self._right_node = (np.where(leaf, own, self.right_) + base).ravel()
        self._roots = base[:, 0].copy()
        self._leaf_value = self.value_.ravel().copy()
        self._n_steps = _tree_depth(self.left_, self.right_)

    # ----------------------------------------------------------------------------- predicting
    def _tree_sum(self, F: np.ndarray) -> np.ndarray:
        """Sum of the leaf values reached by every row of features ``F`` (n, 18)."""
        Xf = F.astype(np.float32)  # the precision sklearn's trees split
        if Xf.shape[0] == 1:  # the run-time path: every node's successor at once, then hops
            succ = np.where(Xf[0].take(self._split_feature) <= self._split_threshold,
                            self._left_node, self._right_node)
            node = self._roots
            for _ in range(self._n_steps):
                node = succ[node]
            return self._leaf_value[node].sum(keepdims=True)
        n, n_nodes = Xf.shape[0], self._split_feature.size
        out = np.empty(n)
        step = max(1, _CHUNK_ELEMENTS // n_nodes)
        for s in range(0, n, step):
            x = Xf[s:s + step]
            offset = (np.arange(x.shape[0], dtype=np.intp) * n_nodes)[:, None]
            succ = np.where(x[:, self._split_feature] <= self._split_threshold,
                            self._left_node, self._right_node)
            succ += offset
            flat = succ.ravel()
            node = self._roots + offset
            for _ in range(self._n_steps):
                node = flat[node]
            out[s:s + step] = self._leaf_value[node - offset].sum(axis=1)
        return out

    def _checked_features(self, X: ArrayLike) -> np.ndarray:
        check_is_fitted(self, "feature_")
        return _features(_check_windows(X, self.n_emg_channels_))

    def decision_function(self, X: ArrayLike) -> np.ndarray:
        """Log-odds ``(n_cases,)`` that a sub-task boundary is in each window."""
        return self._tree_sum(self._checked_features(X)) + self.init_

    def predict_proba(self, X: ArrayLike) -> np.ndarray:
        """Probabilities ``(n_cases, 2)`` in ``classes_`` order: no boundary, boundary."""
        p = expit(self.decision_function(X))
        return np.column_stack([1.0 - p, p])

    def predict(self, X: ArrayLike) -> np.ndarray:
        """True where a boundary is more likely than not (bool array)."""
        return self.decision_function(X) > 0.0

    def boundary_proba(self, window: np.ndarray) -> float:
        """Probability of a boundary in ONE window ``(n_channels, n_frames)``: the run-time path.

        Nothing is checked (the caller owns a well-formed, finite window of the fitted channel
        count and at least 30 frames); the result equals
        ``predict_proba(window[None])[0, 1]``.
        """
        F = _features(np.asarray(window, dtype=np.float64)[None])
        return float(expit(self._tree_sum(F)[0] + self.init_))

    # --------------------------------------------------------------------------- persistence
    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """JSON-able metadata and arrays (``feature``, ``threshold``, ``left``, ``right`` and
        ``value``, the integer ones as int64).

        Raises
        ------
        ValueError
            When ``n_estimators`` or ``max_depth`` were changed after fitting (the state would
            not load).
        """
        check_is_fitted(self, "feature_")
        self._check_params()
        if self.n_estimators != self.feature_.shape[0] or self._n_steps > self.max_depth:
            raise ValueError("n_estimators or max_depth changed since fit: refit before saving")
        rs = self.random_state
        meta = {"type": "BoundaryDetector", "version": _STATE_VERSION,
                "n_estimators": int(self.n_estimators), "max_depth": int(self.max_depth),
                "learning_rate": float(self.learning_rate), "subsample": float(self.subsample),
                "random_state": int(rs) if isinstance(rs, Integral) and not isinstance(rs, bool)
                else None,
                "n_emg_channels": int(self.n_emg_channels_), "prior": float(self.prior_),
                "init": float(self.init_)}
        arrays = {"feature": self.feature_.astype(np.int64),
                  "threshold": self.threshold_.copy(),
                  "left": self.left_.astype(np.int64),
                  "right": self.right_.astype(np.int64),
                  "value": self.value_.copy()}
        return meta, arrays

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray]) -> BoundaryDetector:
        """Rebuild from :meth:`to_state` output, checking every field and array.

        Raises
        ------
        ModelFormatError
            Naming the field or array at fault.
        """
        check_type(meta, "BoundaryDetector", (_STATE_VERSION,))
        check_keys(meta, ("n_estimators", "max_depth", "learning_rate", "subsample",
                          "random_state", "n_emg_channels", "prior", "init"))
        n_trees = check_field(meta, "n_estimators", int, low=1, high=_MAX_ESTIMATORS)
        max_depth = check_field(meta, "max_depth", int, low=1, high=_MAX_DEPTH)
        rate = check_field(meta, "learning_rate", float, low=1e-300, high=1.0)
        subsample = check_field(meta, "subsample", float, low=1e-300, high=1.0)
        seed = check_field(meta, "random_state", (int, type(None)), low=0,
                           high=np.iinfo(np.uint32).max)
        n_emg = check_field(meta, "n_emg_channels", int, low=1, high=_MAX_EMG)
        prior = check_field(meta, "prior", float, low=0.0, high=1.0)
        if not 0.0 < prior < 1.0:
            raise ModelFormatError(f"state field 'prior': must be in (0, 1), got {prior!r}")
        init = check_field(meta, "init", float)

        feature = check_array(arrays, "feature", dtype=np.int64, ndim=2, low=-1,
                              high=_N_FEATURES - 1)
        shape = feature.shape
        if shape[0] != n_trees or not 1 <= shape[1] <= 2 ** (max_depth + 1) - 1:
            raise ModelFormatError(
                f"array 'feature': expected ({n_trees}, max_nodes) with 1 <= max_nodes <= "
                f"{2 ** (max_depth + 1) - 1} (max_depth {max_depth}), got {shape}"
            )
        threshold = check_array(arrays, "threshold", dtype=np.float64, shape=shape, finite=True)
        value = check_array(arrays, "value", dtype=np.float64, shape=shape, finite=True)
        own = np.arange(shape[1])[None, :]
        children = {}
        for name in ("left", "right"):
            a = check_array(arrays, name, dtype=np.int64, shape=shape, low=-1, high=shape[1] - 1)
            if np.any((a >= 0) & (a <= own)):
                t, k = np.argwhere((a >= 0) & (a <= own))[0]
                raise ModelFormatError(
                    f"array {name!r}: node {k} of tree {t} points back to node {a[t, k]} "
                    "(children must come after their parent)"
                )
            children[name] = a.astype(np.intp)
        leaf = children["left"] < 0
        if np.any(leaf != (children["right"] < 0)):
            raise ModelFormatError("array 'right': a node has exactly one child")
        if np.any(leaf != (feature < 0)):
            raise ModelFormatError("array 'feature': must be -1 exactly at the leaves")
        if _tree_depth(children["left"], children["right"]) > max_depth:
            raise ModelFormatError(f"array 'left': trees are deeper than max_depth {max_depth}")

        out = cls(n_estimators=n_trees, max_depth=max_depth, learning_rate=rate,
                  subsample=subsample, random_state=seed)
        out.classes_ = np.array([False, True])
        out.n_emg_channels_ = n_emg
        out.prior_ = prior
        out.feature_ = feature.astype(np.intp)
        out.threshold_ = np.ascontiguousarray(threshold)
        out.left_, out.right_ = children["left"], children["right"]
        out.value_ = np.ascontiguousarray(value)
        out.init_ = init
        out._compile()
        return out
