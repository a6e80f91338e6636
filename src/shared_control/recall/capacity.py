"""Analytical capacity of a majority-bundled program vector (the paper's Fig. 5 model).

A binary program vector (PV) is the bitwise majority of ``N`` stored items. Unbinding a query key
from the PV leaves a noisy copy of the stored actuation vector; cleanup compares it with the
``M`` actuation vectors of the item memory and picks the nearest (Hamming distance).

The model assumes that every stored item and every candidate is an independent, uniformly random
hypervector:

* each bit of the PV agrees with a given stored item with probability
  ``p = 1/2 + C(N-1, (N-1)/2) / 2**N`` for odd ``N`` (the other ``N - 1`` items must not
  out-vote it); an even ``N`` with a random tie-break behaves exactly like ``N + 1``;
* the Hamming distance of the correct actuation is ``Binomial(D, 1 - p)`` and the distance of
  each of the ``M - 1`` distractors is ``Binomial(D, 1/2)``, all independent;
* the correct actuation wins when every distractor is farther; a tie with ``j`` distractors is
  split uniformly (credit ``1 / (j + 1)``).

The race is summed exactly over every distance ``k = 0..D`` in log space (scipy's binomial
``logpmf`` and ``logsf``), so it stays stable for D of 16,384 and beyond.

Real profiles break the independence assumption: the same 19 actuation vectors recur across
hundreds of items, and items of one sub-task differ only by their force vector, so products of
three items can equal a fourth item's key-actuation binding. Majority has negative third-order
terms, so such triples pull the correct similarity down (see ``docs/recall.md``); measured
accuracy on a real profile can therefore fall below this curve.
"""

from __future__ import annotations

import numpy as np
from scipy import special, stats

from shared_control._numbers import check_number
from shared_control._rng import as_generator
from shared_control.hdc import bundle, hamming, random

__all__ = [
    "bit_agreement",
    "min_dim",
    "monte_carlo_accuracy",
    "race_accuracy",
    "recall_accuracy",
    "similarity_margin",
]


def _check_int(value, name: str, minimum: int) -> int:
    return check_number(value, name, low=minimum, integer=True)


def bit_agreement(n_items: int) -> float:
    """Probability that one bit of a majority bundle of ``n_items`` agrees with one item.

    Parameters
    ----------
    n_items : int
        Number of independent random items bundled (N >= 1). Even N uses a random tie-break and
        gives the same value as N + 1.

    Returns
    -------
    float
        ``p = 1/2 + C(N-1, (N-1)/2) / 2**N`` for odd N (1.0 for N = 1).
    """
    n = _check_int(n_items, "n_items", 1)
    if n % 2 == 0:
        n += 1
    m = n - 1
    # C(m, m/2) / 2**n in log space: exact enough for N in the millions.
    log_term = special.gammaln(m + 1) - 2.0 * special.gammaln(m / 2 + 1) - n * np.log(2.0)
    return float(0.5 + np.exp(log_term))


def similarity_margin(n_items: int) -> float:
    """Expected similarity gap ``p - 1/2`` between the correct actuation and a distractor."""
    return bit_agreement(n_items) - 0.5


def _race(log_pmf_c: np.ndarray, log_pmf_d: np.ndarray, log_sf_ge_d: np.ndarray,
          n_candidates: int) -> np.ndarray:
    """P(correct wins) summed over the correct distance k (last axis), ties split uniformly."""
    m = n_candidates
    if m == 1:
        return np.ones(log_pmf_c.shape[:-1])
    # With q = P(d = k), s = P(d >= k), r = s - q for one distractor, the expected credit
    # sum_j C(m-1, j) q^j r^(m-1-j) / (j + 1) equals (s^m - r^m) / (m q)
    # = s^(m-1) * g(q / s) with g(x) = (1 - (1 - x)^m) / (m x), g(0) = 1.
    x = np.exp(np.minimum(log_pmf_d - log_sf_ge_d, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        g = -np.expm1(m * np.log1p(-x)) / (m * x)
    g = np.where(x < 1e-12, 1.0 - (m - 1) * x / 2.0, g)
    # x == 1 (k = D: only the tie remains) gives g = 1/m, which the formula already returns.
    log_credit = (m - 1) * log_sf_ge_d + np.log(np.maximum(g, 1e-300))
    log_terms = log_pmf_c + log_credit
    log_terms = np.where(np.isfinite(log_terms), log_terms, -np.inf)
    return np.exp(special.logsumexp(log_terms, axis=-1))


def race_accuracy(p, dim: int, n_candidates: int):
    """Recall accuracy for a given per-bit agreement ``p`` of the unbound PV with the answer.

    The correct distance is ``Binomial(D, 1 - p)``, each of the ``M - 1`` distractors'
    ``Binomial(D, 1/2)``, independently; ties are split uniformly. :func:`recall_accuracy` calls
    it with ``p = bit_agreement(N)``; passing measured agreements separates the effect of a
    weaker or uneven signal from the effect of correlated candidates.

    Parameters
    ----------
    p : float or array_like of float
        Per-bit agreement(s) in [0, 1].
    dim : int
        Dimension D in bits.
    n_candidates : int
        Candidates M, the correct one included.

    Returns
    -------
    float, or ndarray shaped like ``p``
    """
    pa = np.asarray(p, dtype=np.float64)
    if pa.size == 0 or not np.all((pa >= 0.0) & (pa <= 1.0)):
        raise ValueError(f"p must be in [0, 1], got {p!r}")
    dim = _check_int(dim, "dim", 1)
    m = _check_int(n_candidates, "n_candidates", 1)
    k = np.arange(dim + 1)
    log_pmf_d = stats.binom.logpmf(k, dim, 0.5)
    log_sf_ge_d = stats.binom.logsf(k - 1, dim, 0.5)  # log P(d >= k)
    flat = pa.ravel()
    acc = np.empty(flat.shape[0])
    step = max(1, 2**20 // (dim + 1))  # bound the (n_p, D + 1) temporaries to ~8 MB each
    for start in range(0, flat.shape[0], step):
        chunk = flat[start:start + step].reshape(-1, 1)
        with np.errstate(divide="ignore"):
            log_pmf_c = stats.binom.logpmf(k, dim, 1.0 - chunk)
        acc[start:start + step] = _race(log_pmf_c, log_pmf_d, log_sf_ge_d, m)
    acc = np.clip(acc, 0.0, 1.0)
    return float(acc[0]) if pa.ndim == 0 else acc.reshape(pa.shape)


def recall_accuracy(n_items: int, dim: int, n_candidates: int) -> float:
    """Analytical recall accuracy of a majority-bundled program vector.

    Parameters
    ----------
    n_items : int
        Number of items N bundled into the PV (>= 1).
    dim : int
        Dimension D in bits (>= 1).
    n_candidates : int
        Number of candidate actuations M in the cleanup item memory (>= 1), the correct one
        included.

    Returns
    -------
    float
        Probability in [0, 1] that cleanup returns the stored actuation, ties split uniformly,
        under the independent-random-vectors model described in the module docstring.
    """
    return race_accuracy(bit_agreement(n_items), dim, n_candidates)


def min_dim(n_items: int, n_candidates: int, target: float, max_dim: int = 1 << 20) -> int:
    """Smallest D (bits) whose analytical accuracy reaches ``target`` (bisection).

    Raises
    ------
    ValueError
        When ``target`` is not in (0, 1) or even ``max_dim`` bits do not reach it.
    """
    target = check_number(target, "target", low=0.0, high=1.0, low_open=True, high_open=True)
    if recall_accuracy(n_items, max_dim, n_candidates) < target:
        raise ValueError(f"even dim={max_dim} does not reach accuracy {target}")
    lo, hi = 1, int(max_dim)
    while lo < hi:
        mid = (lo + hi) // 2
        if recall_accuracy(n_items, mid, n_candidates) >= target:
            hi = mid
        else:
            lo = mid + 1
    return lo


def monte_carlo_accuracy(n_items: int, dim: int, n_candidates: int, n_trials: int = 2000,
                         random_state=None) -> tuple[float, float]:
    """Recall accuracy of random program vectors, measured (to check the analytical model).

    Each trial bundles ``n_items`` fresh random items (even N gets a random tie-break), then
    compares the PV with the first item (the correct actuation after unbinding) and with
    ``n_candidates - 1`` fresh random distractors; ties are split uniformly.

    Returns
    -------
    (mean, standard_error) : tuple of float
    """
    n = _check_int(n_items, "n_items", 1)
    dim = _check_int(dim, "dim", 1)
    m = _check_int(n_candidates, "n_candidates", 1)
    t = _check_int(n_trials, "n_trials", 1)
    gen = as_generator(random_state)
    credit = np.empty(t)
    batch = max(1, min(t, 4_000_000 // max(1, n * (dim // 64 + 1))))
    for start in range(0, t, batch):
        b = min(batch, t - start)
        items = random(n * b, dim, gen).reshape(n, b, -1)
        pv = bundle(items, gen)  # (b, n_words), one PV per trial
        d_c = hamming(pv, items[0])  # (b,)
        distract = random((m - 1) * b, dim, gen).reshape(b, m - 1, -1)
        d_d = hamming(pv[:, None, :], distract)  # (b, m - 1)
        closer = (d_d < d_c[:, None]).any(axis=1)
        ties = (d_d == d_c[:, None]).sum(axis=1)
        credit[start:start + b] = np.where(closer, 0.0, 1.0 / (ties + 1))
    mean = float(credit.mean())
    se = float(credit.std(ddof=1) / np.sqrt(t)) if t > 1 else float("nan")
    return mean, se
