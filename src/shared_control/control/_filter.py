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
    "ForwardFilter",
    "LoopHazard",
    "filter_predictions",
    "filter_sequence",
    "indicator_posterior",
    "mixed_transition",
    "scaled_likelihood",
]

# Floors keep one over-confident zero from vetoing a state for ever.
_PROB_FLOOR = 1e-4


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
    post = np.clip(np.asarray(posterior, dtype=np.float64), _PROB_FLOOR, None)
    prior = np.clip(np.asarray(class_prior, dtype=np.float64), _PROB_FLOOR, None)
    lik = (post / prior) ** float(weight)
    return _normalise(lik)


def indicator_posterior(evidence, prior) -> np.ndarray:
    """Per-state ``P(E = 1 | S = i, EMG)`` from the EMG indicator and the DBN's ``P(E = 1 | S)``.

    The EMG indicator compares a "last" and a "not last" prototype with equal weight, so its
    output ``p_i`` is a likelihood ratio ``p_i / (1 - p_i)``; the DBN node ``S -> E`` supplies
    the prior (a loop of 2-6 turns ends on about one turn in four), giving
    ``q_i = pi_i p_i / (pi_i p_i + (1 - pi_i)(1 - p_i))``. Sub-tasks that never end a loop
    (``pi_i`` near 0) are not fooled by a spurious indicator.
    """
    p = np.clip(np.asarray(evidence, dtype=np.float64), 0.0, 1.0)
    pi = np.clip(np.asarray(prior, dtype=np.float64), 0.0, 1.0)
    num = pi * p
    den = num + (1.0 - pi) * (1.0 - p)
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def mixed_transition(t0, t1, q) -> np.ndarray:
    """Rows ``(1 - q_i) T0[i] + q_i T1[i]``: the DBN with a soft, per-state indicator."""
    q = np.asarray(q, dtype=np.float64)[:, None]
    return (1.0 - q) * np.asarray(t0, dtype=np.float64) + q * np.asarray(t1, dtype=np.float64)


class ForwardFilter:
    """Belief over the sub-task of the current segment of one ADL.

    Parameters
    ----------
    initial : (n_states,) array_like
        Distribution of the first segment of a trial.
    """

    def __init__(self, initial) -> None:
        self.initial = _normalise(np.clip(np.asarray(initial, dtype=np.float64), 0.0, None))
        self.belief = self.initial.copy()

    def reset(self) -> None:
        """Start a new trial: the current segment is the first one."""
        self.belief = self.initial.copy()

    def update(self, likelihood) -> np.ndarray:
        """Fold the evidence (scaled likelihood) of the current segment into the belief."""
        lik = np.asarray(likelihood, dtype=np.float64)
        self.belief = _normalise(np.clip(lik, _PROB_FLOOR, None) * self.belief)
        return self.belief

    def predict(self, transition) -> np.ndarray:
        """Move to the next segment: belief becomes ``T.T @ belief`` and is returned."""
        t = np.asarray(transition, dtype=np.float64)
        self.belief = _normalise(self.belief @ t)
        return self.belief


def filter_predictions(posteriors, transitions, initial, class_prior,
                       weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Offline forward filter over one trial's segments.

    Parameters
    ----------
    posteriors : (n_segments - 1, n_states) array_like
        Classifier posterior of the window of each segment ``t-1`` used to predict ``t``.
    transitions : (n_segments - 1, n_states, n_states) array_like
        Transition matrix used to go from segment ``t-1`` to ``t`` (chosen by the indicator of
        segment ``t-1``).
    initial : (n_states,) array_like
        Distribution of the first segment.
    class_prior : (n_states,) array_like
        Classifier training class prior.
    weight : float
        Evidence weight, see :func:`scaled_likelihood`.

    Returns
    -------
    predicted : (n_segments - 1,) int
        ``argmax prior_t`` for ``t = 1 .. n_segments - 1``.
    corrected_previous : (n_segments - 1,) int
        ``argmax belief_{t-1}``, the corrected recognition of segment ``t-1``.
    """
    posteriors = np.asarray(posteriors, dtype=np.float64)
    transitions = np.asarray(transitions, dtype=np.float64)
    f = ForwardFilter(initial)
    n = posteriors.shape[0]
    predicted = np.empty(n, dtype=np.intp)
    corrected = np.empty(n, dtype=np.intp)
    for t in range(n):
        belief = f.update(scaled_likelihood(posteriors[t], class_prior, weight))
        corrected[t] = int(np.argmax(belief))
        predicted[t] = int(np.argmax(f.predict(transitions[t])))
    return predicted, corrected



class LoopHazard:
    """``P(this repetition is the last | it is the k-th)`` for the loops of one ADL.

    The DBN's indicator node has a static prior ``P(E = 1 | S)``; but a loop performed
    ``min_repeats .. max_repeats`` times cannot end on its first turn when ``min_repeats > 1``
    and must end at ``max_repeats``. The hazard of the repeat count ``n`` (empirical
    distribution of the training trials' counts over ``[min_repeats, max_repeats]`` with a
    Dirichlet ``beta`` pseudo-count) replaces the static prior of the loop's last sub-task, given
    how many turns the corrected history already holds.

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
            lo, hi = int(loop.min_repeats), int(loop.max_repeats)
            seen = list(counts.get(loop.last, ()))
            ns = np.arange(lo, hi + 1)
            pn = np.array([seen.count(int(n)) for n in ns], dtype=np.float64) + float(beta)
            pn /= pn.sum()
            h = np.zeros(hi + 2)
            tail = np.cumsum(pn[::-1])[::-1]  # P(n >= k)
            h[lo:hi + 1] = pn / tail
            h[hi + 1:] = 1.0
            self.tables[index[loop.last]] = h

    def prior(self, base, history) -> np.ndarray:
        """Per-state ``P(E = 1)`` for a segment following the (corrected) ``history``."""
        pi = np.array(base, dtype=np.float64)
        for i, h in self.tables.items():
            k = sum(1 for c in history if c == i) + 1
            pi[i] = h[min(k, h.size - 1)]
        return pi


def filter_sequence(posteriors, t0, t1, indicator, indicator_prior, initial, class_prior,
                    weight: float = 1.0, hazard: LoopHazard | None = None) -> np.ndarray:
    """Forward filter of one trial with the DBN's two transition matrices and the EMG indicator.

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
    initial, class_prior, weight
        As in :func:`filter_predictions`.
    hazard : LoopHazard, optional
        Count-dependent indicator prior of the loops (history = corrected estimates so far).

    Returns
    -------
    (n_segments - 1,) int
        ``argmax prior_t`` for ``t = 1 .. n-1``.
    """
    posteriors = np.asarray(posteriors, dtype=np.float64)
    f = ForwardFilter(initial)
    history: list[int] = []
    out = np.empty(posteriors.shape[0], dtype=np.intp)
    for t in range(posteriors.shape[0]):
        belief = f.update(scaled_likelihood(posteriors[t], class_prior, weight))
        pi = indicator_prior if hazard is None else hazard.prior(indicator_prior, history)
        q = indicator_posterior(indicator[t], pi)
        history.append(int(np.argmax(belief)))
        out[t] = int(np.argmax(f.predict(mixed_transition(t0, t1, q))))
    return out
