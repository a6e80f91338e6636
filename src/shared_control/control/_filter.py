"""Error correction: Bayesian forward filtering of sub-task segments.

The DBN of layer 2 gives a transition prior ``T[i, j] = P(s_t = j | s_{t-1} = i, indicator)``;
the sub-task classifier of layer 1 gives, for the window of a segment, a posterior
``P(s | window)``. Dividing the posterior by the classifier's class prior turns it into a scaled
likelihood ``P(window | s)`` (the "hybrid" trick of HMM/ANN speech recognisers), which the
forward algorithm combines with the prior::

    prior_t(j)  = sum_i T[i, j] * belief_{t-1}(i)                  (predict)
    belief_t(j) ∝ L_t(j) * prior_t(j)                              (update with segment t's window)

The prediction of segment ``t`` is ``argmax prior_t``. Compared with feeding the classifier's
arg-max label into the DBN (what the paper integrates), the filter re-estimates segment ``t-1``
from both its own window and what the DBN expected after ``t-2`` (one-step correction), and
keeps the DBN's doubt about it instead of committing to one label.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "HabitContext",
    "LoopHazard",
    "filter_sequence",
    "indicator_posterior",
    "mixed_transition",
    "scaled_likelihood",
]

#: Floor of a posterior or prior probability: one over-confident zero must not veto a
#: state for ever.
PROB_FLOOR = 1e-4


def _normalise(p: np.ndarray) -> np.ndarray:
    s = float(p.sum())
    if not np.isfinite(s) or s <= 0.0:
        return np.full(p.shape, 1.0 / p.size)
    return p / s


def scaled_likelihood(posterior, class_prior, weight: float = 1.0) -> np.ndarray:
    """Classifier posterior divided by its training class prior, normalised to sum to 1.

    Parameters
    ----------
    posterior : (n_states,) array_like
        ``predict_proba`` row of the sub-task classifier, in state order.
    class_prior : (n_states,) array_like
        Fraction of training windows of each state (zeros are floored).
    weight : float
        Exponent applied to the likelihood (evidence weight; 1 = plain Bayes, < 1 tempers an
        over-confident classifier).
    """
    post = np.clip(np.asarray(posterior, dtype=np.float64), PROB_FLOOR, None)
    prior = np.clip(np.asarray(class_prior, dtype=np.float64), PROB_FLOOR, None)
    lik = (post / prior) ** float(weight)
    return _normalise(lik)


def indicator_posterior(evidence, prior, weight: float = 1.0) -> np.ndarray:
    """Per-state ``P(E = 1 | S = i, EMG)`` from the EMG indicator and the DBN's ``P(E = 1 | S)``.

    The EMG indicator compares a "last" and a "not last" prototype with equal weight, so its
    output ``p_i`` is a likelihood ratio ``p_i / (1 - p_i)``; the DBN node ``S -> E`` supplies
    the prior (a loop of 2-6 turns ends on about one turn in four), giving
    ``q_i = pi_i p_i / (pi_i p_i + (1 - pi_i)(1 - p_i))``. Sub-tasks that never end a loop
    (``pi_i`` near 0) are not fooled by a spurious indicator.

    ``weight`` tempers the likelihood ratio, ``(p_i / (1 - p_i)) ** weight``: the prototypes'
    output is near 0 or 1 even when they are wrong (10-25 % of the recurrent segments of the
    synthetic twin), so the plain ratio (``weight = 1``) overrules the loop hazard too often.
    """
    p = np.clip(np.asarray(evidence, dtype=np.float64), 0.0, 1.0)
    pi = np.clip(np.asarray(prior, dtype=np.float64), 0.0, 1.0)
    w = float(weight)
    if w == 1.0:
        a, b = p, 1.0 - p
    else:
        # Tempered ratio; p is kept off 0 and 1 so that 0 ** w and 1 ** w stay decisive only
        # as far as the floor allows.
        pc = np.clip(p, PROB_FLOOR, 1.0 - PROB_FLOOR)
        a, b = pc ** w, (1.0 - pc) ** w
    num = pi * a
    den = num + (1.0 - pi) * b
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def mixed_transition(t0, t1, q) -> np.ndarray:
    """Rows ``(1 - q_i) T0[i] + q_i T1[i]``: the DBN with a soft, per-state indicator."""
    q = np.asarray(q, dtype=np.float64)[:, None]
    return (1.0 - q) * np.asarray(t0, dtype=np.float64) + q * np.asarray(t1, dtype=np.float64)


class LoopHazard:
    """``P(this repetition is the last | it is the k-th)`` for the loops of one ADL.

    The DBN's indicator node has a static prior ``P(E = 1 | S)``; but a loop performed
    ``min_repeats .. max_repeats`` times cannot end on its first turn when ``min_repeats > 1``
    and must end at ``max_repeats`` (an open-ended loop, ``max_repeats=None``, never must).
    The hazard of the repeat count ``n`` (empirical distribution of the training trials' counts
    over ``[min_repeats, max_repeats]`` with a Dirichlet ``beta`` pseudo-count) replaces the
    static prior of the loop's last sub-task, given how many turns the corrected history
    already holds.

    Parameters
    ----------
    labels : sequence of str
        The ADL's sub-tasks (state order).
    loops : sequence of Loop
        ``profile.loops(adl)``.
    counts : dict of str to list of int
        Per loop (keyed by its ``last`` sub-task), the number of turns in each training trial.
    beta : float
        Pseudo-count added to every allowed repeat count.
    """

    def __init__(self, labels, loops, counts: dict, beta: float = 1.0) -> None:
        index = {s: i for i, s in enumerate(labels)}
        self.tables: dict[int, np.ndarray] = {}
        for loop in loops:
            seen = [int(n) for n in counts.get(loop.last, ())]
            lo = int(loop.min_repeats)
            if loop.max_repeats is None:
                # An open-ended loop: the support reaches past the longest training count by
                # as much again, and beyond it the hazard stays at a coin flip (nothing seen
                # tells when the user stops).
                top = max([lo, *seen])
                hi, beyond = top + max(2, top - lo + 1), 0.5
            else:
                hi, beyond = int(loop.max_repeats), 1.0
            ns = np.arange(lo, hi + 1)
            pn = np.array([seen.count(int(n)) for n in ns], dtype=np.float64) + float(beta)
            pn /= pn.sum()
            h = np.zeros(hi + 2)
            tail = np.cumsum(pn[::-1])[::-1]  # P(n >= k)
            h[lo:hi + 1] = pn / tail
            h[hi + 1:] = beyond
            if loop.max_repeats is None:
                h[hi] = beyond
            self.tables[index[loop.last]] = h

    def prior(self, base, history) -> np.ndarray:
        """Per-state ``P(E = 1)`` for a segment following the (corrected) ``history``."""
        pi = np.array(base, dtype=np.float64)
        for i, h in self.tables.items():
            k = sum(1 for c in history if c == i) + 1
            pi[i] = h[min(k, h.size - 1)]
        return pi


class HabitContext:
    """Second-order transition counts of one user's ADL: ``P(s_t | s_{t-2}, s_{t-1})``.

    The DBN is first order, so a user's own habit of doing two adjacent steps the other way
    round (``a, c, b, d`` instead of ``a, b, c, d``) leaves it undecided after ``c``: ``b`` (the
    swap) and ``d`` (the habitual order) both follow ``c`` in training. The sub-task before
    decides. The counts ``n(a, b, c)`` of the training trials are shrunk towards the DBN's row
    with a Dirichlet prior of ``kappa`` pseudo-counts,
    ``P(c | a, b) = (n(a, b, c) + kappa T_q[b, c]) / (n(a, b) + kappa)``, so an unseen pair
    ``(a, b)`` (a recognition error, a slip) falls back to the DBN. Transitions out of the last
    sub-task of a loop stay first order: there the repeat count, the loop hazard and the EMG
    indicator decide, not the sub-task before.

    Parameters
    ----------
    labels : sequence of str
        The ADL's sub-tasks (state order).
    sequences : iterable of sequence of str
        Training trials' segment labels, one sequence per trial.
    kappa : float
        Pseudo-count of the DBN prior (> 0).
    first_order : iterable of str
        Sub-tasks whose outgoing transition stays the DBN's (the loops' last sub-tasks).
    """

    def __init__(self, labels, sequences, kappa: float = 1.0, first_order=()) -> None:
        if not float(kappa) > 0.0:
            raise ValueError(f"kappa must be > 0, got {kappa!r}")
        labels = list(labels)
        index = {s: i for i, s in enumerate(labels)}
        n = len(labels)
        counts = np.zeros((n + 1, n, n))  # row n: the start of a trial
        for seq in sequences:
            ids = [n] + [index[s] for s in seq]
            for a, b, c in zip(ids[:-2], ids[1:-1], ids[2:], strict=False):
                counts[a, b, c] += 1.0
        self.counts = counts
        self.kappa = float(kappa)
        pair = counts.sum(axis=2)
        lam = pair / (pair + self.kappa)
        for s in first_order:
            if s in index:
                lam[:, index[s]] = 0.0
        self.lam = lam
        freq = np.divide(counts, pair[:, :, None], out=np.zeros_like(counts),
                         where=pair[:, :, None] > 0)
        self._data = lam[:, :, None] * freq

    def predict(self, joint, transition) -> np.ndarray:
        """Next pair belief ``B'[b, c] = sum_a B[a, b] P(c | a, b)`` from ``B[a, b]``.

        ``joint`` is ``(n_states + 1, n_states)`` (row ``n_states``: no sub-task before) and
        ``transition`` the DBN's (indicator-mixed) first-order matrix.
        """
        joint = np.asarray(joint, dtype=np.float64)
        back = (joint * (1.0 - self.lam)).sum(axis=0)
        return np.einsum("ab,abc->bc", joint, self._data) + back[:, None] * transition


def filter_sequence(posteriors, t0, t1, indicator, indicator_prior, initial, class_prior,
                    weight: float = 1.0, hazard: LoopHazard | None = None, *,
                    indicator_weight: float = 1.0,
                    context: HabitContext | None = None) -> np.ndarray:
    """Forward filter of one trial with the DBN's two transition matrices and the EMG indicator.

    The loop hazard needs the number of turns already done, which the filter does not know for
    sure: the belief is kept jointly over the sub-task and the turn count of every loop (exact
    marginalisation, a handful of count combinations per trial), and, with ``context``, over
    the previous sub-task too (second-order habits, :class:`HabitContext`).

    Parameters
    ----------
    posteriors : (n_segments - 1, n_states)
        Classifier posteriors of segments ``0 .. n-2``.
    t0, t1 : (n_states, n_states)
        DBN transitions given indicator 0 / 1.
    indicator : (n_segments - 1, n_states)
        Per-state EMG indicator of each segment (``P(last | segment is state i, EMG)``).
    indicator_prior : (n_states,)
        The DBN's ``P(E = 1 | S)``.
    initial : (n_states,)
        Distribution of the first segment.
    class_prior : (n_states,)
        The classifier's training class prior.
    weight : float
        Evidence weight, see :func:`scaled_likelihood`.
    hazard : LoopHazard, optional
        Count-dependent indicator prior of the loops.
    indicator_weight : float
        Exponent of the EMG indicator's likelihood ratio, see :func:`indicator_posterior`.
    context : HabitContext, optional
        Second-order transitions of the user (None: the DBN's first-order ones).

    Returns
    -------
    (n_segments - 1,) int
        ``argmax prior_t`` for ``t = 1 .. n-1``.
    """
    posteriors = np.asarray(posteriors, dtype=np.float64)
    t0 = np.asarray(t0, dtype=np.float64)
    t1 = np.asarray(t1, dtype=np.float64)
    indicator = np.asarray(indicator, dtype=np.float64)
    n = t0.shape[0]
    init = _normalise(np.clip(np.asarray(initial, dtype=np.float64), 0.0, None))
    tables = {} if hazard is None else dict(hazard.tables)
    loops = sorted(tables)
    slot = {s: k for k, s in enumerate(loops)}
    # belief[counts] = B[a, b]: a the sub-task before (row n: none), b the current segment's;
    # without context only row n is used (a first-order filter). Counts are capped where the
    # hazard table stops changing, which bounds the number of combinations.
    caps = [tables[s].size - 2 for s in loops]
    start = np.zeros((n + 1, n))
    start[n] = init
    belief = {tuple(0 for _ in loops): start}
    out = np.empty(posteriors.shape[0], dtype=np.intp)
    for t in range(posteriors.shape[0]):
        lik = np.clip(scaled_likelihood(posteriors[t], class_prior, weight), PROB_FLOOR, None)
        total = 0.0
        for key in belief:
            belief[key] = belief[key] * lik[None, :]
            total += float(belief[key].sum())
        if not np.isfinite(total) or total <= 0.0:
            belief = {key: np.full((n + 1, n), 1.0 / ((n + 1) * n)) for key in belief}
            total = float(len(belief))
        nxt: dict[tuple, np.ndarray] = {}
        for key, joint in belief.items():
            joint = joint / total
            pi = np.array(indicator_prior, dtype=np.float64)
            for s, h in tables.items():
                pi[s] = h[min(key[slot[s]] + 1, h.size - 1)]
            trans = mixed_transition(t0, t1, indicator_posterior(indicator[t], pi,
                                                                 indicator_weight))
            if context is None:
                pair = joint.sum(axis=0)[:, None] * trans
            else:
                pair = context.predict(joint, trans)
            # Segment t becomes "the sub-task before"; a loop's last sub-task adds a turn.
            for b in range(n):
                new = list(key)
                if b in slot:
                    k = slot[b]
                    new[k] = min(new[k] + 1, caps[k])
                new = tuple(new)
                if new not in nxt:
                    nxt[new] = np.zeros((n + 1, n))
                if context is None:
                    nxt[new][n] += pair[b]
                else:
                    nxt[new][b] += pair[b]
        belief = nxt
        out[t] = int(np.argmax(sum(j.sum(axis=0) for j in belief.values())))
    return out
