"""Counts and compiled probability tables of one ADL's network (internal to the intent layer).

:class:`AdlTables` holds what :class:`~shared_control.intent.IntentModel` fits per ADL: the
counts (the saved state) and the smoothed, backed-off tables compiled from them (what
predictions read). Notation as in ``_model.py``: ``K`` labels, ``e`` the indicator, ``i`` the
previous sub-task, ``j`` the next.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from shared_control.errors import UnknownLabelError
from shared_control.intent._hazard import fit_logistic, sigmoid, visit_features

__all__ = [
    "AdlTables",
    "code_trials",
    "count_tables",
    "logit",
    "prior_hazard",
    "reshape_by_visits",
]


@dataclass
class AdlTables:
    """Counts and compiled probability tables of one ADL."""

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

    def row(self, code: int, ind: float | None) -> np.ndarray:
        """First-order ``P(S_t | S_{t-1} = code, E_{t-1} = ind)``.

        ``code`` -1 is the start of a trial (``P(S_0)``), -2 an unknown previous sub-task (the
        prior); ``ind`` None marginalises the indicator.
        """
        if code == -1:
            return self.initial
        if code == -2:
            return self.prior
        if ind is None:
            return self.marginal[code]
        w = self.weight(code, ind)
        return (1.0 - w) * self.conditional[0, code] + w * self.conditional[1, code]

    def rows(self, codes: np.ndarray, w: np.ndarray | None) -> np.ndarray:
        """:meth:`row` for many steps: ``codes`` (n,) int, ``w`` (n,) indicators (NaN: none)."""
        out = np.empty((codes.size, len(self.labels)))
        known = codes >= 0
        kc = codes[known]
        if w is None:
            out[known] = self.marginal[kc]
        else:
            missing = np.isnan(w[known])
            wk = np.where(missing, 0.0, w[known])
            wk = np.asarray(self.weight(kc, wk), dtype=np.float64)
            c0, c1 = self.conditional[0, kc], self.conditional[1, kc]
            hard = (1.0 - wk)[:, None] * c0 + wk[:, None] * c1
            hard[missing] = self.marginal[kc[missing]]
            out[known] = hard
        out[codes == -1] = self.initial
        out[codes == -2] = self.prior
        return out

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


def prior_hazard(tab: AdlTables, i: int, n_visits: int) -> float:
    """``P(continue | k = n_visits)`` for previous sub-task ``i`` (a fitted one)."""
    if np.isnan(tab.hazard_coef[i, 0]):
        table = tab.hazard_table[i]
        return float(table[min(n_visits, table.size) - 1])
    a, b = tab.hazard_coef[i]
    return float(sigmoid(a + b * (n_visits - 1)))


def logit(p: float) -> float:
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


def count_tables(
    labels: tuple[str, ...],
    trials: list[tuple[list[int], list[int]]],
    duration_aware: bool,
) -> AdlTables:
    """Count the transitions (and visits, when ``duration_aware``) of one ADL's coded trials.

    Parameters
    ----------
    labels : tuple of str
        The ADL's ``K`` labels; codes index them.
    trials : list of (codes, indicators)
        One pair of equal-length integer lists per trial.
    duration_aware : bool
        Also tally the continue / move-on outcomes by visit count.
    """
    k = len(labels)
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
    visits = _count_visits(trials, k) if duration_aware else np.zeros((k, 1, 2))
    return AdlTables(labels=labels, first_counts=first, trans_counts=trans, visit_counts=visits)


def reshape_by_visits(tab: AdlTables, base: np.ndarray, codes: list[int]) -> np.ndarray:
    """The duration-aware row: ``base`` (first-order row) reshaped by the repeat count.

    ``codes`` is the trial so far (``codes[-1]`` the previous sub-task, a known code). The
    first-order row already splits its mass between the sub-tasks done in this trial (continue)
    and the others (move on) at the sub-task's average rate; the hazard shifts that split by
    how much more or less likely continuing is after k visits (naive Bayes: posterior log-odds
    = row log-odds + hazard log-odds - average log-odds).
    """
    prev = codes[-1]
    if not tab.hazard_fitted[prev]:
        return base
    done = np.zeros(len(tab.labels), dtype=bool)
    done[[c for c in codes if c >= 0]] = True
    mass_done = float(base[done].sum())
    if not 0.0 < mass_done < 1.0:
        return base  # every label already done (or none has mass): nothing to reshape
    q_k = prior_hazard(tab, prev, codes.count(prev))
    q = float(sigmoid(logit(mass_done) + logit(q_k) - logit(tab.hazard_pooled[prev])))
    return np.where(done, base * (q / mass_done), base * ((1.0 - q) / (1.0 - mass_done)))


def code_trials(
    seqs: list[tuple[str, list[str]]],
    inds: list[list[int]] | None,
    vocab: Mapping[str, tuple[str, ...]],
) -> tuple[dict[str, list[str]], dict[str, list[tuple[list[int], list[int]]]]]:
    """Integer codes of checked training trials, per ADL.

    Label order is the given vocabulary, then order of first appearance. Returns the labels and
    the ``(codes, indicators)`` of each trial per ADL (indicators 0 when ``inds`` is None).

    Raises
    ------
    UnknownLabelError
        For a sub-task outside the vocabulary given for its ADL.
    """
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
    return label_lists, coded
