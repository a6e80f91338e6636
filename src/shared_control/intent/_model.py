"""Short-term intent prediction: one dynamic Bayesian network per ADL (the paper, Sec. III-C).

Each ADL's network relates the sub-task of a segment to the sub-task and the binary EMG indicator
of the segment before it (Fig. 1b), queried as ``P(subtask_t | subtask_{t-1}, indicator_{t-1})``.
The conditionals are fitted by counting transitions with numpy and additive (Dirichlet) smoothing,
then compiled into a lookup table; :meth:`IntentModel.network` wraps the very same tables into
pgmpy ``TabularCPD`` s, so the network can be printed, checked and extended with pgmpy's tools.

Notation used below: ``K`` sub-task labels of an ADL, ``e`` the indicator (1 = "the current
repetition of a recurrent sub-task is the last one"), ``i`` the previous sub-task, ``j`` the next.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator

from shared_control.errors import DataFormatError, ModelFormatError, UnknownLabelError
from shared_control.intent._hazard import fit_logistic, sigmoid, visit_features

__all__ = ["IntentModel"]

_FORMAT = "shared_control.intent.IntentModel"
_FORMAT_VERSION = 1
_UNKNOWN_POLICIES = ("prior", "raise")
_DURATION_MODELS = ("empirical", "logistic")


@dataclass
class _AdlTables:
    """Counts and compiled probability tables of one ADL (internal)."""

    labels: tuple[str, ...]
    first_counts: np.ndarray  # (K,) sub-task of segment 0
    trans_counts: np.ndarray  # (2, K, K) [e, i, j] transitions i -> j with indicator e on i
    visit_counts: np.ndarray  # (K, M, 2) [i, k - 1, z] steps from the k-th visit of i, z=1 continue
    index: dict[str, int] = field(default_factory=dict)
    initial: np.ndarray | None = None  # (K,)  P(S_0)
    conditional: np.ndarray | None = None  # (2, K, K) P(S_t = j | S_{t-1} = i, E_{t-1} = e)
    indicator_prior: np.ndarray | None = None  # (K,) P(E = 1 | S = i)
    marginal: np.ndarray | None = None  # (K, K) P(S_t = j | S_{t-1} = i), E marginalised
    prior: np.ndarray | None = None  # (K,) fallback for an unknown previous sub-task
    hazard_pooled: np.ndarray | None = None  # (K,) overall continue rate of i (NaN: no hazard)
    hazard_fitted: np.ndarray | None = None  # (K,) bool, both outcomes seen from i
    hazard_table: np.ndarray | None = None  # (K, M) empirical P(Z = 1 | k) for k = 1 .. M
    hazard_coef: np.ndarray | None = None  # (K, 2) logistic [a, b], NaN where not fitted
    noise: float = 0.0  # flip probability of hard indicator evidence

    def weight(self, code: int | np.ndarray, ind: float | np.ndarray) -> float | np.ndarray:
        """Posterior ``P(E_{t-1} = 1 | evidence)`` for a hard (0/1) or soft indicator value."""
        if self.noise <= 0.0:
            return ind
        prior1 = self.indicator_prior[code]
        hard = (ind == 0.0) | (ind == 1.0)
        like1 = np.where(ind == 1.0, 1.0 - self.noise, self.noise)
        post = like1 * prior1 / (like1 * prior1 + (1.0 - like1) * (1.0 - prior1))
        return np.where(hard, post, ind) if np.ndim(post) else float(post if hard else ind)

    def compile(
        self,
        alpha: float,
        duration_model: str = "empirical",
        penalty: float = 1.0,
        noise: float = 0.0,
    ) -> None:
        """Turn the counts into smoothed, backed-off conditionals (see IntentModel's Notes)."""
        k = len(self.labels)
        self.index = {label: n for n, label in enumerate(self.labels)}
        self.initial = _smooth(self.first_counts, alpha)
        trans = self.trans_counts
        n_next = trans.sum(axis=(0, 1))
        self.prior = _smooth(n_next, alpha)
        n_ie = trans.sum(axis=2)  # (2, K)
        n_i = n_ie.sum(axis=0)  # (K,)
        markov = np.empty((k, k))
        for i in range(k):
            markov[i] = _smooth(trans[:, i, :].sum(axis=0), alpha) if n_i[i] > 0 else self.prior
        cond = np.empty((2, k, k))
        for e in range(2):
            for i in range(k):
                # Back off to the indicator-free row when (i, e) never occurred: an indicator
                # firing on a sub-task that never showed it says nothing about what follows.
                cond[e, i] = _smooth(trans[e, i], alpha) if n_ie[e, i] > 0 else markov[i]
        self.conditional = cond
        denominator = n_i + 2.0 * alpha
        with np.errstate(invalid="ignore", divide="ignore"):
            ind = np.where(denominator > 0, (n_ie[1] + alpha) / denominator, 0.5)
        self.indicator_prior = ind
        self.marginal = (1.0 - ind)[:, None] * cond[0] + ind[:, None] * cond[1]
        self.noise = noise
        self._compile_hazard(alpha, duration_model, penalty)

    def _compile_hazard(self, alpha: float, duration_model: str, penalty: float) -> None:
        vc = self.visit_counts  # (K, M, 2)
        k, m = vc.shape[:2]
        per_z = vc.sum(axis=1)  # (K, 2)
        self.hazard_fitted = (per_z[:, 0] > 0) & (per_z[:, 1] > 0)
        self.hazard_table = np.full((k, m), np.nan)
        self.hazard_coef = np.full((k, 2), np.nan)
        self.hazard_pooled = np.full(k, np.nan)
        for i in np.flatnonzero(self.hazard_fitted):
            n_k = vc[i].sum(axis=1)  # steps at each visit count
            pooled = per_z[i, 1] / per_z[i].sum()
            self.hazard_pooled[i] = pooled
            # Shrink each visit count's continue fraction towards the sub-task's overall rate.
            table = (vc[i, :, 1] + penalty * pooled) / np.maximum(n_k + penalty, 1e-300)
            # A visit count never reached in training takes the rate of the count before it.
            for j in range(m):
                if n_k[j] == 0:
                    table[j] = table[j - 1] if j else pooled
            self.hazard_table[i] = table
            if duration_model == "logistic":
                rows = np.flatnonzero(n_k > 0)
                x = np.column_stack([np.ones(2 * rows.size), np.tile(rows.astype(float), 2)])
                y = np.repeat([0.0, 1.0], rows.size)
                w = np.concatenate([vc[i, rows, 0], vc[i, rows, 1]])
                self.hazard_coef[i] = fit_logistic(x, y, penalty, weights=w)


def _smooth(counts: np.ndarray, alpha: float) -> np.ndarray:
    """Additive smoothing ``(n + alpha) / (N + K alpha)``; uniform when there is nothing at all."""
    counts = np.asarray(counts, dtype=np.float64)
    total = counts.sum() + alpha * counts.size
    if total <= 0:
        return np.full(counts.size, 1.0 / counts.size)
    return (counts + alpha) / total


def _check_indicator(value: Any, where: str) -> float | None:
    """``None`` (unknown), a hard 0/1 or a soft probability in [0, 1], as a float."""
    if value is None:
        return None
    if isinstance(value, bool | np.bool_):
        return float(value)
    if isinstance(value, Integral | np.integer):
        if int(value) in (0, 1):
            return float(value)
    elif isinstance(value, Real | np.floating):
        v = float(value)
        if 0.0 <= v <= 1.0:
            return v
    raise ValueError(
        f"{where}: indicator must be None, 0, 1 or a probability in [0, 1], got {value!r}"
    )


class IntentModel(BaseEstimator):
    """Predict the user's next sub-task with one dynamic Bayesian network per ADL.

    The network of an ADL (the paper's Fig. 1b) has, per segment ``t``, the sub-task ``S_t`` and
    the binary EMG indicator ``E_t`` ("this repetition of a recurrent sub-task is the last one"),
    with ``S_t -> E_t`` inside a slice and ``S_{t-1} -> S_t``, ``E_{t-1} -> S_t`` across slices.
    Predictions are the query ``P(S_t | S_{t-1}, E_{t-1})``.

    Parameters
    ----------
    alpha : float, default=0.1
        Additive (symmetric Dirichlet) smoothing added to every count: each table row is
        ``(n_ij + alpha) / (n_i + K alpha)``, so a transition never seen in training keeps a small
        nonzero probability (about ``alpha / n_i``). 0.1 keeps the habitual transition dominant
        with the 4 training trials per subject of the paper (one observation gives it
        ``1.1 / (1 + 0.1 K)``, 0.5 with ``K = 12`` labels) while still letting the Bayesian filter
        of the integration layer recover from a wrong step.
    use_indicator : bool, default=True
        Condition on the EMG indicator of the previous segment. ``False`` gives the first-order
        Markov chain ``P(S_t | S_{t-1})`` (the baseline), and predictions ignore any indicator.
    duration_aware : bool, default=False
        Beyond the paper (its Sec. IV-D future work): also fit, per (ADL, sub-task), a hazard of
        going back round a loop as a function of how many times the previous sub-task has been
        done in the trial, which shifts the network's prediction (see Notes). Used by the
        ``*_history`` and ``*_sequence`` methods, which see the trial so far; the single-step
        methods and :meth:`transition_matrix` stay first-order.
    duration_model : {"logistic", "empirical"}, default="logistic"
        Form of the hazard ``P(continue | k)``: a logistic ``sigmoid(a + b (k - 1))`` (smooth, so
        it extrapolates to repeat counts never seen in training); or the continue fraction
        observed at each visit count ``k``, shrunk towards the sub-task's overall rate (a count
        never reached in training takes the rate of the one before). On the synthetic twin the
        logistic form is the more robust with a noisy indicator (``docs/intent.md``).
    duration_penalty : float, default=1.0
        Regularisation of the hazard: the pseudo-count of the shrinkage (empirical) or the L2
        strength on the slope ``b`` (logistic, keeps it finite when a user always stops after
        exactly the same number of repetitions).
    indicator_noise : float in [0, 0.5), default=0.0
        Assumed probability that a hard (0/1) indicator given at prediction time is flipped
        (the errors of layer 1's EMG indicator; training uses the true indicator). 0 is the
        paper's model; above 0 the evidence becomes ``P(E_{t-1} = 1 | observed)`` by Bayes'
        rule with the prior ``P(E = 1 | S = i)``, and :meth:`network` gains an
        ``observed_indicator`` child of each ``indicator`` node. Soft indicator values are
        taken as already calibrated probabilities and are not changed.
    unknown_subtask : {"prior", "raise"}, default="prior"
        What a previous sub-task the ADL never showed in training does: ``"prior"`` predicts the
        ADL's prior, the distribution of sub-tasks over every segment ``t >= 1`` (an unknown label
        says nothing about where in the ADL the user is, so the first-segment distribution would be
        biased towards the start); ``"raise"`` raises :class:`UnknownLabelError`.

    Attributes
    ----------
    activities_ : tuple of str
        ADLs seen in training, in order of first appearance.
    classes_ : dict of str to ndarray of str
        Per ADL, the sub-task labels (training order of first appearance, or the ``labels``
        passed to :meth:`fit`); probability arrays are ordered by them.
    n_sequences_ : dict of str to int
        Training sequences per ADL.
    initial_, prior_, indicator_prior_ : dict of str to ndarray of shape (K,)
        ``P(S_0)``, the unknown-sub-task fallback and ``P(E = 1 | S = i)``.
    conditional_ : dict of str to ndarray of shape (2, K, K)
        ``P(S_t = j | S_{t-1} = i, E_{t-1} = e)`` indexed ``[e, i, j]`` (the lookup table).
    hazard_table_ : dict of str to ndarray of shape (K, M)
        Empirical duration hazard ``P(continue | k)`` per previous sub-task and visit count
        ``k = 1 .. M`` (NaN rows where not fitted; all NaN without ``duration_aware``).
    hazard_coef_ : dict of str to ndarray of shape (K, 2)
        Logistic hazard ``[a, b]`` per previous sub-task (NaN rows where not fitted, and all NaN
        unless ``duration_model="logistic"``).

    Notes
    -----
    *Fitting.* Transitions ``i -> j`` are counted with the indicator ``e`` of segment ``i``.
    Without indicators (any corpus of plain sequences) every segment counts as ``e = 0``. A row
    ``(i, e)`` never seen backs off to the indicator-free row of ``i``; a sub-task never seen as a
    previous one (e.g. the last sub-task of the ADL) backs off to the ADL's prior. These backed-off
    rows are part of the table and of the pgmpy CPDs alike. ``P(E = 1 | S = i)`` is the smoothed
    fraction ``(n_i1 + alpha) / (n_i + 2 alpha)`` over segments with a successor.

    *Start of a trial.* Segment 0 has no previous one: ``previous=None`` gives ``P(S_0)``, the
    smoothed first-segment distribution. The paper (and :meth:`score`) evaluates from ``t = 1``.

    *Soft indicator.* A probability ``p`` in (0, 1) (e.g. the EMG indicator's output) mixes the
    two conditionals, ``(1 - p) P(. | i, 0) + p P(. | i, 1)`` (Jeffrey's rule); ``None``
    marginalises with ``P(E = 1 | S = i)``.

    *Duration-aware.* At step ``t`` the previous sub-task ``i`` has been done ``k`` times in the
    trial so far; the step *continues* (``Z = 1``) when the next sub-task was already done earlier
    in the trial (another comb stroke, another untwist) and *moves on* (``Z = 0``) otherwise. Per
    (ADL, ``i``) with both outcomes in training, a hazard ``q_k = P(Z = 1 | k)`` is fitted
    (``duration_model``). The first-order row (given the indicator, if any) puts mass ``B`` on
    the sub-tasks already done in the trial; the prediction moves that mass to
    ``sigmoid(logit B + logit q_k - logit q)``, with ``q`` the sub-task's overall continue rate
    (naive Bayes: the row carries the indicator's evidence, the hazard the repeat count's),
    keeping the proportions inside the done and not-done groups. Where ``q_k = q`` the
    first-order row is unchanged. Sub-tasks without a fitted hazard keep the first-order row.
    """

    def __init__(
        self,
        alpha: float = 0.1,
        use_indicator: bool = True,
        duration_aware: bool = False,
        duration_model: str = "logistic",
        duration_penalty: float = 1.0,
        indicator_noise: float = 0.0,
        unknown_subtask: str = "prior",
    ) -> None:
        self.alpha = alpha
        self.use_indicator = use_indicator
        self.duration_aware = duration_aware
        self.duration_model = duration_model
        self.duration_penalty = duration_penalty
        self.indicator_noise = indicator_noise
        self.unknown_subtask = unknown_subtask

    # ------------------------------------------------------------------ fitting

    def _check_params(self) -> None:
        if not isinstance(self.alpha, Real) or not math.isfinite(self.alpha) or self.alpha < 0:
            raise ValueError(f"alpha must be a finite number >= 0, got {self.alpha!r}")
        pen = self.duration_penalty
        if not isinstance(pen, Real) or not math.isfinite(pen) or pen < 0:
            raise ValueError(f"duration_penalty must be a finite number >= 0, got {pen!r}")
        noise = self.indicator_noise
        if not isinstance(noise, Real) or not 0.0 <= noise < 0.5:
            raise ValueError(f"indicator_noise must be a number in [0, 0.5), got {noise!r}")
        if self.duration_model not in _DURATION_MODELS:
            raise ValueError(
                f"duration_model must be one of {_DURATION_MODELS}, got {self.duration_model!r}"
            )
        if self.unknown_subtask not in _UNKNOWN_POLICIES:
            raise ValueError(
                f"unknown_subtask must be one of {_UNKNOWN_POLICIES}, got {self.unknown_subtask!r}"
            )

    def fit(
        self,
        sequences: Iterable[tuple[str, Sequence[str]]],
        indicators: Iterable[Sequence[int]] | None = None,
        *,
        labels: Mapping[str, Sequence[str]] | None = None,
    ) -> IntentModel:
        """Fit one network per ADL from labelled trials.

        Parameters
        ----------
        sequences : iterable of (str, sequence of str)
            One ``(adl, [sub-task of segment 0, 1, ...])`` per trial (``Dataset.sequences()``).
        indicators : iterable of sequence of {0, 1}, optional
            Parallel to ``sequences``: the EMG indicator of each segment (``Dataset.indicators()``).
            The indicator of segment ``t - 1`` is the evidence for segment ``t``. Ignored when
            ``use_indicator=False``; without it every segment counts as indicator 0.
        labels : mapping of str to sequence of str, optional
            Per ADL, the full sub-task vocabulary (e.g. ``{a: profile.subtasks(a)}``), so that
            sub-tasks absent from the training trials still get smoothed probability. A trial
            with a sub-task outside its ADL's vocabulary raises :class:`UnknownLabelError`.

        Returns
        -------
        IntentModel
            ``self``.
        """
        self._check_params()
        seqs = _check_sequences(sequences)
        inds = None
        if indicators is not None:
            inds = _check_indicators(indicators, seqs)
        if not self.use_indicator:
            inds = None
        vocab = _check_vocabulary(labels)

        # Codes per ADL, label order = vocabulary then first appearance.
        label_lists: dict[str, list[str]] = {}
        index: dict[str, dict[str, int]] = {}
        coded: dict[str, list[tuple[list[int], list[int]]]] = {}
        for n, (adl, seq) in enumerate(seqs):
            if adl not in index:
                given = vocab.get(adl)
                label_lists[adl] = list(given) if given is not None else []
                index[adl] = {lab: c for c, lab in enumerate(label_lists[adl])}
                coded[adl] = []
            idx = index[adl]
            codes = []
            for t, lab in enumerate(seq):
                c = idx.get(lab)
                if c is None:
                    if adl in vocab:
                        raise UnknownLabelError(
                            f"sequence {n} ({adl!r}), segment {t}: sub-task {lab!r} is not in the "
                            f"vocabulary given for {adl!r}"
                        )
                    c = idx[lab] = len(label_lists[adl])
                    label_lists[adl].append(lab)
                codes.append(c)
            ind = list(inds[n]) if inds is not None else [0] * len(codes)
            coded[adl].append((codes, ind))

        tables: dict[str, _AdlTables] = {}
        for adl, trials in coded.items():
            k = len(label_lists[adl])
            first = np.zeros(k)
            trans = np.zeros((2, k, k))
            firsts = np.fromiter((c[0] for c, _ in trials), dtype=np.int64, count=len(trials))
            np.add.at(first, firsts, 1.0)
            src, dst, ev = [], [], []
            for codes, ind in trials:
                src.extend(codes[:-1])
                dst.extend(codes[1:])
                ev.extend(ind[:-1])
            if src:
                np.add.at(trans, (np.asarray(ev), np.asarray(src), np.asarray(dst)), 1.0)
            visit_counts = np.zeros((k, 1, 2))
            if self.duration_aware:
                visit_counts = _count_visits(trials, k)
            tables[adl] = _AdlTables(
                labels=tuple(label_lists[adl]),
                first_counts=first,
                trans_counts=trans,
                visit_counts=visit_counts,
            )
            tables[adl].compile(
                float(self.alpha),
                self.duration_model,
                float(self.duration_penalty),
                float(self.indicator_noise),
            )
        self._set_fitted(tables, {adl: len(trials) for adl, trials in coded.items()})
        return self

    def _set_fitted(self, tables: dict[str, _AdlTables], n_sequences: dict[str, int]) -> None:
        self._tables = tables
        self.activities_ = tuple(tables)
        self.classes_ = {a: np.array(t.labels, dtype=object) for a, t in tables.items()}
        self.n_sequences_ = dict(n_sequences)
        self.initial_ = {a: t.initial for a, t in tables.items()}
        self.prior_ = {a: t.prior for a, t in tables.items()}
        self.indicator_prior_ = {a: t.indicator_prior for a, t in tables.items()}
        self.conditional_ = {a: t.conditional for a, t in tables.items()}
        self.hazard_table_ = {a: t.hazard_table for a, t in tables.items()}
        self.hazard_coef_ = {a: t.hazard_coef for a, t in tables.items()}

    # ------------------------------------------------------------------ lookups

    def _check_fitted(self) -> dict[str, _AdlTables]:
        tables = getattr(self, "_tables", None)
        if tables is None:
            from sklearn.exceptions import NotFittedError

            raise NotFittedError("this IntentModel is not fitted yet; call fit() first")
        return tables

    def _table(self, activity: str) -> _AdlTables:
        tables = self._check_fitted()
        try:
            return tables[activity]
        except (KeyError, TypeError):
            raise UnknownLabelError(
                f"unknown activity {activity!r}; the model knows {list(tables)}"
            ) from None

    def _code(self, tab: _AdlTables, activity: str, previous: Any) -> int:
        """Index of ``previous``; -1 for the start of a trial, -2 for an unknown sub-task."""
        if previous is None:
            return -1
        c = tab.index.get(previous) if isinstance(previous, str) else None
        if c is not None:
            return c
        if self.unknown_subtask == "raise":
            raise UnknownLabelError(
                f"activity {activity!r} has no sub-task {previous!r}; known: {list(tab.labels)}"
            )
        return -2

    def _indicator(self, value: Any, where: str) -> float | None:
        v = _check_indicator(value, where)
        return v if self.use_indicator else None

    def _row(self, tab: _AdlTables, code: int, ind: float | None) -> np.ndarray:
        """First-order ``P(S_t | S_{t-1} = code, E_{t-1} = ind)``."""
        if code == -1:
            return tab.initial
        if code == -2:
            return tab.prior
        if ind is None:
            return tab.marginal[code]
        w = tab.weight(code, ind)
        return (1.0 - w) * tab.conditional[0, code] + w * tab.conditional[1, code]

    def labels_(self, activity: str) -> tuple[str, ...]:
        """The sub-task labels of ``activity``, in the order of every probability array."""
        return self._table(activity).labels

    # ------------------------------------------------------------------ single step

    def predict_proba_next(
        self, activity: str, previous: str | None, indicator: float | None = None
    ) -> dict[str, float]:
        """``P(S_t | S_{t-1} = previous, E_{t-1} = indicator)`` for one step.

        Parameters
        ----------
        activity : str
            The ADL (from layer 1); unknown raises :class:`UnknownLabelError`.
        previous : str or None
            The sub-task of the previous segment; ``None`` at the start of a trial (gives the
            first-segment distribution). An unknown sub-task follows ``unknown_subtask``.
        indicator : {0, 1}, float in [0, 1] or None, optional
            The EMG indicator of the previous segment. ``None`` marginalises it with its fitted
            prior given ``previous``; a float is soft evidence. Ignored by the Markov-chain model.

        Returns
        -------
        dict of str to float
            Probability of every label of the ADL (in ``labels_(activity)`` order), summing to 1.
        """
        tab = self._table(activity)
        row = self._row(
            tab, self._code(tab, activity, previous), self._indicator(indicator, "indicator")
        )
        return dict(zip(tab.labels, row.tolist(), strict=True))

    def predict_next(
        self, activity: str, previous: str | None, indicator: float | None = None
    ) -> str:
        """The most probable next sub-task (ties go to the first label in ``labels_`` order)."""
        tab = self._table(activity)
        row = self._row(
            tab, self._code(tab, activity, previous), self._indicator(indicator, "indicator")
        )
        return tab.labels[int(np.argmax(row))]

    # ------------------------------------------------------------------ batches

    def predict_proba_next_batch(
        self,
        activity: str,
        previous: Sequence[str | None],
        indicators: Sequence[float | None] | None = None,
    ) -> np.ndarray:
        """:meth:`predict_proba_next` for many steps of one ADL at once.

        Parameters
        ----------
        activity : str
            The ADL.
        previous : sequence of str or None
            Previous sub-task of every step.
        indicators : sequence of {0, 1, float, None}, optional
            Parallel to ``previous``; ``None`` (the whole argument or an element) marginalises.

        Returns
        -------
        ndarray of shape (n_steps, K)
            Rows ordered by ``labels_(activity)``.
        """
        tab = self._table(activity)
        n = len(previous)
        if indicators is not None and len(indicators) != n:
            raise ValueError(f"indicators has {len(indicators)} entries but previous has {n}")
        codes = np.array([self._code(tab, activity, p) for p in previous], dtype=np.int64)
        w = None
        if indicators is not None:
            vals = [_check_indicator(v, f"indicators[{m}]") for m, v in enumerate(indicators)]
            if self.use_indicator:
                w = np.array([np.nan if v is None else v for v in vals], dtype=np.float64)
        k = len(tab.labels)
        out = np.empty((n, k))
        known = codes >= 0
        kc = codes[known]
        if w is None:
            out[known] = tab.marginal[kc]
        else:
            missing = np.isnan(w[known])
            wk = np.where(missing, 0.0, w[known])
            wk = np.asarray(tab.weight(kc, wk), dtype=np.float64)
            c0, c1 = tab.conditional[0, kc], tab.conditional[1, kc]
            hard = (1.0 - wk)[:, None] * c0 + wk[:, None] * c1
            hard[missing] = tab.marginal[kc[missing]]
            out[known] = hard
        out[codes == -1] = tab.initial
        out[codes == -2] = tab.prior
        return out

    def predict_next_batch(
        self,
        activity: str,
        previous: Sequence[str | None],
        indicators: Sequence[float | None] | None = None,
    ) -> list[str]:
        """:meth:`predict_next` for many steps of one ADL at once."""
        proba = self.predict_proba_next_batch(activity, previous, indicators)
        labels = self._table(activity).labels
        return [labels[c] for c in np.argmax(proba, axis=1)] if len(proba) else []

    # ------------------------------------------------------------------ history (duration-aware)

    def predict_proba_next_history(
        self,
        activity: str,
        history: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> dict[str, float]:
        """Next-sub-task probabilities given the whole trial so far.

        Parameters
        ----------
        activity : str
            The ADL.
        history : sequence of str
            Sub-tasks of segments ``0 .. t-1`` (empty at the start of a trial).
        indicators : sequence of {0, 1, float, None}, optional
            Parallel to ``history``; only the last entry (the evidence ``E_{t-1}``) is used.

        Returns
        -------
        dict of str to float
            As :meth:`predict_proba_next`. With ``duration_aware=True`` the repeat count of the
            previous sub-task and the set of sub-tasks already done reshape the row (class Notes);
            otherwise it equals ``predict_proba_next(activity, history[-1], indicators[-1])``.
        """
        tab = self._table(activity)
        if indicators is not None and len(indicators) != len(history):
            raise ValueError(
                f"indicators has {len(indicators)} entries but history has {len(history)}"
            )
        codes = [self._code(tab, activity, h) for h in history]
        ind = None
        if indicators is not None and len(indicators):
            ind = self._indicator(indicators[-1], "indicators[-1]")
        row = self._history_row(tab, codes, ind)
        return dict(zip(tab.labels, row.tolist(), strict=True))

    def predict_next_history(
        self,
        activity: str,
        history: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> str:
        """The most probable next sub-task given the trial so far."""
        proba = self.predict_proba_next_history(activity, history, indicators)
        return max(proba, key=proba.__getitem__)

    def _history_row(
        self, tab: _AdlTables, codes: list[int], ind: float | None, observed: bool = True
    ) -> np.ndarray:
        """Duration-aware row; ``observed=False`` takes a 0/1 ``ind`` as the true indicator."""
        if not codes:
            return tab.initial
        prev = codes[-1]
        if not self.duration_aware or prev < 0:
            return self._row(tab, prev, ind)
        if ind is not None and 0.0 < ind < 1.0:
            # Soft evidence: mix the predictions given each true indicator value.
            row0 = self._history_row(tab, codes, 0.0, observed=False)
            return (1.0 - ind) * row0 + ind * self._history_row(tab, codes, 1.0, observed=False)
        base = (
            self._row(tab, prev, ind)
            if ind is None or observed
            else tab.conditional[int(ind), prev]
        )
        if not tab.hazard_fitted[prev]:
            return base
        # The first-order row already splits its mass between the sub-tasks done in this trial
        # (continue) and the others (move on) at the sub-task's average rate; the hazard shifts
        # that split by how much more or less likely continuing is after k visits (naive Bayes:
        # posterior log-odds = row log-odds + hazard log-odds - average log-odds).
        done = np.zeros(len(tab.labels), dtype=bool)
        done[[c for c in codes if c >= 0]] = True
        mass_done = float(base[done].sum())
        if not 0.0 < mass_done < 1.0:
            return base  # every label already done (or none has mass): nothing to reshape
        q_k = _prior_hazard(tab, prev, codes.count(prev))
        q = float(sigmoid(_logit(mass_done) + _logit(q_k) - _logit(tab.hazard_pooled[prev])))
        return np.where(done, base * (q / mass_done), base * ((1.0 - q) / (1.0 - mass_done)))

    def hazard(self, activity: str, subtask: str, n_visits: int) -> float | None:
        """Fitted prior ``P(continue)`` after the ``n_visits``-th occurrence of ``subtask``.

        "Continue" means that the next sub-task is one already done in the trial (another round
        of a loop). Returns ``None`` when no hazard was fitted for it (``duration_aware=False``,
        or the sub-task always continued or always moved on in training).
        """
        tab = self._table(activity)
        c = tab.index.get(subtask)
        if c is None:
            raise UnknownLabelError(f"activity {activity!r} has no sub-task {subtask!r}")
        if isinstance(n_visits, bool) or not isinstance(n_visits, Integral) or n_visits < 1:
            raise ValueError(f"n_visits must be an integer >= 1, got {n_visits!r}")
        if not tab.hazard_fitted[c]:
            return None
        return _prior_hazard(tab, c, int(n_visits))

    def predict_proba_sequence(
        self,
        activity: str,
        sequence: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> np.ndarray:
        """Predicted distribution of every segment ``t = 1 ..`` of a trial from its true past.

        Parameters
        ----------
        activity : str
            The ADL.
        sequence : sequence of str
            The trial's sub-tasks (ideal input: the true previous sub-tasks are the evidence).
        indicators : sequence of {0, 1, float, None}, optional
            Parallel to ``sequence``.

        Returns
        -------
        ndarray of shape (len(sequence) - 1, K)
            Row ``t - 1`` predicts ``sequence[t]``.
        """
        if indicators is not None and len(indicators) != len(sequence):
            raise ValueError(
                f"indicators has {len(indicators)} entries but sequence has {len(sequence)}"
            )
        if not self.duration_aware:
            prev_ind = None if indicators is None else list(indicators[:-1])
            return self.predict_proba_next_batch(activity, list(sequence[:-1]), prev_ind)
        tab = self._table(activity)
        codes = [self._code(tab, activity, s) for s in sequence]
        out = np.empty((max(len(codes) - 1, 0), len(tab.labels)))
        for t in range(1, len(codes)):
            ind = None
            if indicators is not None:
                ind = self._indicator(indicators[t - 1], f"indicators[{t - 1}]")
            out[t - 1] = self._history_row(tab, codes[:t], ind)
        return out

    def predict_sequence(
        self,
        activity: str,
        sequence: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> list[str]:
        """Most probable sub-task of every segment ``t = 1 ..`` (:meth:`predict_proba_sequence`)."""
        proba = self.predict_proba_sequence(activity, sequence, indicators)
        labels = self._table(activity).labels
        return [labels[c] for c in np.argmax(proba, axis=1)] if len(proba) else []

    def score(
        self,
        sequences: Iterable[tuple[str, Sequence[str]]],
        indicators: Iterable[Sequence[float | None]] | None = None,
    ) -> float:
        """Accuracy of next-sub-task prediction over every step ``t >= 1`` (repetitions included).

        Returns NaN when no sequence has a second segment.
        """
        seqs = _check_sequences(sequences)
        inds = None if indicators is None else _check_indicators(indicators, seqs, soft=True)
        hits = total = 0
        for n, (adl, seq) in enumerate(seqs):
            pred = self.predict_sequence(adl, seq, None if inds is None else inds[n])
            hits += sum(p == s for p, s in zip(pred, seq[1:], strict=True))
            total += len(pred)
        return hits / total if total else float("nan")

    # ------------------------------------------------------------------ filtering support

    def transition_matrix(
        self, activity: str, indicator: float | None = None
    ) -> tuple[tuple[str, ...], np.ndarray]:
        """The first-order transition matrix of ``activity`` for Bayesian filtering.

        Parameters
        ----------
        activity : str
            The ADL.
        indicator : {0, 1}, float in [0, 1] or None, optional
            Evidence on the previous segment's indicator, as in :meth:`predict_proba_next`.

        Returns
        -------
        labels : tuple of str
            Row and column order.
        matrix : ndarray of shape (K, K)
            ``matrix[i, j] = P(S_t = labels[j] | S_{t-1} = labels[i], indicator)``; rows sum to 1.
            A forward step is ``belief_t = belief_{t-1} @ matrix``. The duration term is not in it.
        """
        tab = self._table(activity)
        ind = self._indicator(indicator, "indicator")
        if ind is None:
            m = tab.marginal
        else:
            m = (1.0 - ind) * tab.conditional[0] + ind * tab.conditional[1]
        return tab.labels, m.copy()

    # ------------------------------------------------------------------ pgmpy

    def network(self, activity: str):
        """The pgmpy ``DynamicBayesianNetwork`` of ``activity``, with its ``TabularCPD`` s.

        The CPDs hold exactly the model's tables: ``P(subtask_0)`` (first segment),
        ``P(indicator_t | subtask_t)`` and ``P(subtask_1 | subtask_0, indicator_0)``; nodes are
        ``("subtask", t)`` and ``("indicator", t)``, state names the sub-task labels and 0/1.
        Without the indicator it is the Markov chain ``subtask_0 -> subtask_1``. Use
        ``.get_constant_bn()`` for the two-slice ``DiscreteBayesianNetwork`` (nodes
        ``subtask_0`` ...) and pgmpy's ``VariableElimination`` or ``DBNInference`` on it. The
        returned object is a fresh copy; editing it does not change this model.
        """
        from shared_control.intent._network import build_network

        tab = self._table(activity)
        if self.use_indicator:
            return build_network(
                tab.labels,
                tab.initial,
                tab.conditional,
                tab.indicator_prior,
                indicator_noise=float(self.indicator_noise),
            )
        return build_network(tab.labels, tab.initial, tab.marginal, None)

    # ------------------------------------------------------------------ persistence

    def to_dict(self) -> dict[str, Any]:
        """The fitted model as plain JSON-able data (lists of floats and labels, no pickle).

        The counts are stored and the tables recompiled on load, so a saved model cannot carry
        probability tables that disagree with its counts.
        """
        self._check_fitted()
        return {
            "format": _FORMAT,
            "version": _FORMAT_VERSION,
            "params": {k: v for k, v in self.get_params().items()},
            "activities": [
                {
                    "name": adl,
                    "labels": list(tab.labels),
                    "n_sequences": int(self.n_sequences_[adl]),
                    "first_counts": tab.first_counts.tolist(),
                    "transition_counts": tab.trans_counts.tolist(),
                    "visit_counts": tab.visit_counts.tolist(),
                }
                for adl, tab in self._tables.items()
            ],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> IntentModel:
        """Rebuild a model saved by :meth:`to_dict`; anything malformed raises ModelFormatError."""
        return _from_dict(cls, data)


def _prior_hazard(tab: _AdlTables, i: int, n_visits: int) -> float:
    """``P(continue | k = n_visits)`` for previous sub-task ``i`` (a fitted one)."""
    if np.isnan(tab.hazard_coef[i, 0]):
        table = tab.hazard_table[i]
        return float(table[min(n_visits, table.size) - 1])
    a, b = tab.hazard_coef[i]
    return float(sigmoid(a + b * (n_visits - 1)))


def _logit(p: float) -> float:
    p = min(max(float(p), 1e-12), 1.0 - 1e-12)
    return math.log(p / (1.0 - p))


def _count_visits(trials: list[tuple[list[int], list[int]]], k: int) -> np.ndarray:
    """Tally of the continue / move-on outcome of every step by previous sub-task and visit."""
    prev_l, visits_l, cont_l = [], [], []
    for codes, _ in trials:
        visits, cont = visit_features(codes)
        prev_l.append(np.asarray(codes[:-1], dtype=np.int64))
        visits_l.append(visits)
        cont_l.append(cont)
    prev = np.concatenate(prev_l)
    if not prev.size:
        return np.zeros((k, 1, 2))
    visits = np.concatenate(visits_l)
    cont = np.concatenate(cont_l)
    visit_counts = np.zeros((k, int(visits.max()), 2))
    np.add.at(visit_counts, (prev, visits - 1, cont), 1.0)
    # Keep only sub-tasks with both outcomes (the others get no hazard), so saved models are
    # canonical and their size does not grow with sub-tasks that never loop.
    per_z = visit_counts.sum(axis=1)
    keep = (per_z[:, 0] > 0) & (per_z[:, 1] > 0)
    visit_counts[~keep] = 0.0
    used = np.flatnonzero(visit_counts.sum(axis=(0, 2)) > 0)
    m = int(used.max()) + 1 if used.size else 1
    return visit_counts[:, :m]


# ---------------------------------------------------------------------- input checks


def _check_sequences(sequences: Iterable[tuple[str, Sequence[str]]]) -> list[tuple[str, list[str]]]:
    if isinstance(sequences, str | bytes) or not isinstance(sequences, Iterable):
        raise DataFormatError("sequences must be an iterable of (activity, [sub-task, ...]) pairs")
    out = []
    for n, item in enumerate(sequences):
        try:
            adl, seq = item
        except (TypeError, ValueError):
            raise DataFormatError(
                f"sequence {n}: expected an (activity, [sub-task, ...]) pair, got {item!r:.80}"
            ) from None
        if not isinstance(adl, str) or not adl:
            raise DataFormatError(f"sequence {n}: activity must be a non-empty string, got {adl!r}")
        if isinstance(seq, str | bytes):
            raise DataFormatError(f"sequence {n} ({adl!r}): sub-tasks must be a list, not a string")
        seq = list(seq)
        if not seq:
            raise DataFormatError(f"sequence {n} ({adl!r}): has no segments")
        for t, lab in enumerate(seq):
            if not isinstance(lab, str) or not lab:
                raise DataFormatError(
                    f"sequence {n} ({adl!r}), segment {t}: sub-task must be a non-empty string, "
                    f"got {lab!r}"
                )
        out.append((str(adl), [str(s) for s in seq]))
    return out


def _check_indicators(
    indicators: Iterable[Sequence[Any]], seqs: list[tuple[str, list[str]]], *, soft: bool = False
) -> list[list[Any]]:
    inds = list(indicators)
    if len(inds) != len(seqs):
        raise DataFormatError(
            f"indicators has {len(inds)} entries but there are {len(seqs)} sequences"
        )
    out = []
    for n, (ind, (adl, seq)) in enumerate(zip(inds, seqs, strict=True)):
        if isinstance(ind, str | bytes) or not isinstance(ind, Iterable):
            raise DataFormatError(f"indicators {n} ({adl!r}): must be a list of 0/1 per segment")
        ind = list(ind)
        if len(ind) != len(seq):
            raise DataFormatError(
                f"indicators {n} ({adl!r}): {len(ind)} values for {len(seq)} segments"
            )
        for t, v in enumerate(ind):
            if soft:
                try:
                    _check_indicator(v, "")
                except ValueError:
                    raise DataFormatError(
                        f"indicators {n} ({adl!r}), segment {t}: expected None, 0, 1 or a "
                        f"probability, got {v!r}"
                    ) from None
            elif isinstance(v, bool | np.bool_) or (
                isinstance(v, Integral | np.integer) and int(v) in (0, 1)
            ):
                continue
            else:
                raise DataFormatError(
                    f"indicators {n} ({adl!r}), segment {t}: expected 0 or 1, got {v!r}"
                )
        out.append([v if v is None or soft else int(v) for v in ind])
    return out


def _check_vocabulary(labels: Mapping[str, Sequence[str]] | None) -> dict[str, tuple[str, ...]]:
    if labels is None:
        return {}
    if not isinstance(labels, Mapping):
        raise DataFormatError("labels must map each activity to its list of sub-task labels")
    out = {}
    for adl, labs in labels.items():
        if isinstance(labs, str | bytes):
            raise DataFormatError(f"labels[{adl!r}]: must be a list of sub-task names")
        labs = tuple(labs)
        if not labs or not all(isinstance(s, str) and s for s in labs):
            raise DataFormatError(f"labels[{adl!r}]: must be a non-empty list of non-empty strings")
        if len(set(labs)) != len(labs):
            raise DataFormatError(f"labels[{adl!r}]: has duplicate sub-task names")
        out[str(adl)] = labs
    return out


# ---------------------------------------------------------------------- persistence helpers


def _fail(where: str, problem: str) -> ModelFormatError:
    return ModelFormatError(f"IntentModel dict, {where}: {problem}")


def _float_array(value: Any, shape: tuple[int, ...], where: str, *, counts: bool) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(where, "must be nested lists of numbers") from None
    if arr.shape != shape:
        raise _fail(where, f"has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise _fail(where, "holds a non-finite number")
    if counts and np.any(arr < 0):
        raise _fail(where, "holds a negative count")
    return arr


def _count_array(value: Any, k: int, where: str) -> np.ndarray:
    """A (K, M, 2) array of counts with any M >= 1."""
    if (
        not isinstance(value, list)
        or len(value) != k
        or not value
        or not isinstance(value[0], list)
    ):
        raise _fail(where, f"must be {k} lists of [move_on, continue] pairs")
    m = len(value[0])
    if m < 1:
        raise _fail(where, "must have at least one visit count")
    return _float_array(value, (k, m, 2), where, counts=True)


def _from_dict(cls: type[IntentModel], data: Mapping[str, Any]) -> IntentModel:
    if not isinstance(data, Mapping):
        raise _fail("top level", "must be a mapping")
    if data.get("format") != _FORMAT:
        raise _fail("format", f"expected {_FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != _FORMAT_VERSION:
        raise _fail("version", f"unsupported version {data.get('version')!r}")
    params = data.get("params")
    if not isinstance(params, Mapping):
        raise _fail("params", "must be a mapping")
    allowed = set(cls().get_params())
    if set(params) != allowed:
        raise _fail("params", f"expected keys {sorted(allowed)}, got {sorted(params)}")
    model = cls(**params)
    try:
        model._check_params()
    except ValueError as exc:
        raise _fail("params", str(exc)) from None
    for name in ("use_indicator", "duration_aware"):
        if not isinstance(params[name], bool):
            raise _fail(f"params.{name}", "must be true or false")
    acts = data.get("activities")
    if not isinstance(acts, list) or not acts:
        raise _fail("activities", "must be a non-empty list")
    tables: dict[str, _AdlTables] = {}
    n_sequences: dict[str, int] = {}
    for a, entry in enumerate(acts):
        where = f"activities[{a}]"
        if not isinstance(entry, Mapping):
            raise _fail(where, "must be a mapping")
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise _fail(f"{where}.name", "must be a non-empty string")
        if name in tables:
            raise _fail(f"{where}.name", f"duplicate activity {name!r}")
        labels = entry.get("labels")
        if (
            not isinstance(labels, list)
            or not labels
            or not all(isinstance(s, str) and s for s in labels)
        ):
            raise _fail(f"{where}.labels", "must be a non-empty list of non-empty strings")
        if len(set(labels)) != len(labels):
            raise _fail(f"{where}.labels", "has duplicate labels")
        k = len(labels)
        n_seq = entry.get("n_sequences")
        if isinstance(n_seq, bool) or not isinstance(n_seq, int) or n_seq < 1:
            raise _fail(f"{where}.n_sequences", "must be a positive integer")
        first = _float_array(entry.get("first_counts"), (k,), f"{where}.first_counts", counts=True)
        trans = _float_array(
            entry.get("transition_counts"), (2, k, k), f"{where}.transition_counts", counts=True
        )
        if not math.isclose(float(first.sum()), n_seq, rel_tol=0, abs_tol=1e-6):
            raise _fail(
                f"{where}.first_counts", f"sum to {first.sum():g}, expected n_sequences={n_seq}"
            )
        if not model.use_indicator and trans[1].sum() > 0:
            raise _fail(f"{where}.transition_counts", "indicator-1 counts in a model without it")
        visit_counts = _count_array(entry.get("visit_counts"), k, f"{where}.visit_counts")
        if not model.duration_aware and visit_counts.any():
            raise _fail(
                f"{where}.visit_counts", "duration counts in a model without duration_aware"
            )
        tab = _AdlTables(
            labels=tuple(labels),
            first_counts=first,
            trans_counts=trans,
            visit_counts=visit_counts,
        )
        tab.compile(
            float(model.alpha),
            model.duration_model,
            float(model.duration_penalty),
            float(model.indicator_noise),
        )
        tables[name] = tab
        n_sequences[name] = n_seq
    model._set_fitted(tables, n_sequences)
    return model
