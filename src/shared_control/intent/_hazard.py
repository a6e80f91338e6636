"""Logistic "continue the loop" hazard used by the duration-aware intent model.

At each step ``t >= 1`` of a trial the previous sub-task ``p = s[t-1]`` has been performed ``k``
times so far (``k >= 1``, counting ``s[t-1]`` itself). The step *continues* when the next sub-task
``s[t]`` was already done earlier in the trial (the user goes back round a loop: another comb
stroke, another untwist) and *moves on* when ``s[t]`` is new in the trial. The prior hazard
``P(continue | p, k)`` is fitted per previous sub-task ``p``, either empirically (the continue
fraction at each ``k``, shrunk towards the sub-task's overall rate) or as a logistic
``sigmoid(a_p + b_p * (k - 1))``; the EMG indicator enters afterwards as evidence on the
continue / move-on variable (see ``IntentModel``). It is the paper's proposed future work
(Sec. IV-D, a Boltzmann-style noisily-rational term): the longer someone has combed, the less
likely they continue, so ``b_p`` is expected to be negative for a self-loop. The logistic fit is an
L2-penalised regression solved by Newton's method on two parameters, fast and deterministic.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fit_logistic", "sigmoid", "visit_features"]

#: Ridge on the intercept: tiny, only there so that Newton's Hessian is always invertible.
_INTERCEPT_RIDGE = 1e-6


def sigmoid(z: np.ndarray | float) -> np.ndarray | float:
    """The logistic function, computed without overflow."""
    z = np.asarray(z, dtype=np.float64)
    out = np.empty_like(z)
    pos = z >= 0
    out[pos] = 1.0 / (1.0 + np.exp(-z[pos]))
    ez = np.exp(z[~pos])
    out[~pos] = ez / (1.0 + ez)
    return out if out.ndim else float(out)


def fit_logistic(
    x: np.ndarray,
    y: np.ndarray,
    penalty: float,
    *,
    weights: np.ndarray | None = None,
    max_iter: int = 50,
    tol: float = 1e-10,
) -> np.ndarray:
    """Fit an L2-penalised logistic regression by Newton's method.

    Parameters
    ----------
    x : ndarray of shape (n_samples, n_features)
        Design matrix whose first column is the constant 1 (the intercept, barely penalised).
    y : ndarray of shape (n_samples,)
        0/1 outcomes.
    penalty : float
        L2 strength on every coefficient but the intercept (>= 0). The penalised objective is
        ``-loglik + penalty / 2 * ||w[1:]||^2``; with separable data (a loop always left after
        exactly ``n`` repetitions) it keeps the slope finite.
    weights : ndarray of shape (n_samples,), optional
        Sample weights (counts of identical rows).

    Returns
    -------
    ndarray of shape (n_features,)
        The coefficients.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n_features = x.shape[1]
    ridge = np.full(n_features, float(penalty))
    ridge[0] = _INTERCEPT_RIDGE
    sw = np.ones(len(y)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = np.zeros(n_features)
    for _ in range(max_iter):
        p = sigmoid(x @ w)
        grad = x.T @ (sw * (p - y)) + ridge * w
        hess = (x * (sw * p * (1.0 - p))[:, None]).T @ x + np.diag(ridge)
        step = np.linalg.solve(hess, grad)
        w -= step
        if float(np.max(np.abs(step))) < tol:
            break
    return w


def visit_features(sequence: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Visit counts and continue outcomes of every step ``t >= 1`` of one coded sequence.

    Parameters
    ----------
    sequence : list of int
        Sub-task codes of one trial, one per segment.

    Returns
    -------
    n_visits : ndarray of int, shape (len(sequence) - 1,)
        How many times ``sequence[t-1]`` occurs in ``sequence[:t]``, for ``t = 1 ..``.
    cont : ndarray of int, shape (len(sequence) - 1,)
        1 when ``sequence[t]`` occurs in ``sequence[:t]`` (the step goes back round a loop).
    """
    n = len(sequence)
    n_visits = np.zeros(max(n - 1, 0), dtype=np.int64)
    cont = np.zeros(max(n - 1, 0), dtype=np.int64)
    seen: dict[int, int] = {}
    for t in range(1, n):
        prev = sequence[t - 1]
        seen[prev] = seen.get(prev, 0) + 1
        n_visits[t - 1] = seen[prev]
        cont[t - 1] = 1 if sequence[t] in seen else 0
    return n_visits, cont
