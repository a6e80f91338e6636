"""Build the pgmpy two-slice dynamic Bayesian network of one ADL from fitted probability tables.

pgmpy is imported here (the run-time path, the numpy lookup tables of
:class:`~shared_control.intent.IntentModel`, never calls it), with its own deprecation chatter
silenced.

The network is the paper's Fig. 1b, one slice per segment (sub-task occurrence):

    S_t   the sub-task of segment t (states: the ADL's labels)
    E_t   the binary EMG indicator of segment t (states 0, 1: "this is the last repetition")

with edges ``S_t -> E_t`` (the indicator's prior depends on the sub-task) inside a slice and
``S_{t-1} -> S_t``, ``E_{t-1} -> S_t`` between slices. Without the indicator the network is the
first-order Markov chain ``S_{t-1} -> S_t``.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

with warnings.catch_warnings():
    # pgmpy 1.1.2 warns about its estimators module moving when the inference package is
    # imported; that is pgmpy-internal and not actionable for our users.
    warnings.simplefilter("ignore", FutureWarning)
    warnings.simplefilter("ignore", DeprecationWarning)
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.inference import DBNInference, VariableElimination
    from pgmpy.models import DynamicBayesianNetwork

__all__ = ["INDICATOR", "OBSERVED", "SUBTASK", "build_network", "import_pgmpy"]

#: Node names of the dynamic network (pgmpy nodes are ``(name, time_slice)``).
SUBTASK = "subtask"
INDICATOR = "indicator"
OBSERVED = "observed_indicator"


def import_pgmpy() -> dict[str, Any]:
    """The pgmpy classes we use, by name."""
    return {
        "TabularCPD": TabularCPD,
        "DBNInference": DBNInference,
        "VariableElimination": VariableElimination,
        "DynamicBayesianNetwork": DynamicBayesianNetwork,
    }


def build_network(
    labels: tuple[str, ...],
    initial: np.ndarray,
    conditional: np.ndarray,
    indicator_prior: np.ndarray | None,
    *,
    indicator_noise: float = 0.0,
):
    """The pgmpy ``DynamicBayesianNetwork`` of one ADL.

    Parameters
    ----------
    labels : tuple of str
        Sub-task labels (state names of ``S``), length ``K``.
    initial : ndarray of shape (K,)
        ``P(S_0)``, the first-segment distribution.
    conditional : ndarray of shape (2, K, K) or (K, K)
        ``P(S_t = j | S_{t-1} = i, E_{t-1} = e)`` as ``[e, i, j]``; or ``[i, j]`` without the
        indicator.
    indicator_prior : ndarray of shape (K,) or None
        ``P(E_t = 1 | S_t = i)``; ``None`` builds the network without the indicator.
    indicator_noise : float, default 0.0
        Above 0, each ``indicator`` node gets an ``observed_indicator`` child that flips it with
        this probability (the evidence of layer 1 is then put on ``observed_indicator``).

    Returns
    -------
    pgmpy.models.DynamicBayesianNetwork
        The network with its ``TabularCPD`` s for slices 0 and 1, checked with ``check_model``.
    """
    pg = import_pgmpy()
    tabular = pg["TabularCPD"]
    labels = list(labels)
    k = len(labels)
    s0, s1 = (SUBTASK, 0), (SUBTASK, 1)
    e0, e1 = (INDICATOR, 0), (INDICATOR, 1)
    dbn = pg["DynamicBayesianNetwork"]()
    edges = [(s0, s1)]
    if indicator_prior is not None:
        edges += [(s0, e0), (s1, e1), (e0, s1)]
    else:
        # A lone node needs adding explicitly for slice 0 and 1 to exist without edges into it.
        dbn.add_node(SUBTASK)
    dbn.add_edges_from(edges)

    cpds = [
        tabular(s0, k, np.asarray(initial, dtype=float).reshape(k, 1), state_names={s0: labels})
    ]
    if indicator_prior is None:
        # TabularCPD columns enumerate the evidence states; values[j, i] = P(S_1=j | S_0=i).
        cpds.append(
            tabular(
                s1,
                k,
                np.asarray(conditional, dtype=float).T,
                evidence=[s0],
                evidence_card=[k],
                state_names={s1: labels, s0: labels},
            )
        )
    else:
        prior1 = np.asarray(indicator_prior, dtype=float)
        for s, e in ((s0, e0), (s1, e1)):
            cpds.append(
                tabular(
                    e,
                    2,
                    np.vstack([1.0 - prior1, prior1]),
                    evidence=[s],
                    evidence_card=[k],
                    state_names={e: [0, 1], s: labels},
                )
            )
        # Evidence order (S_0, E_0): the last evidence varies fastest, so column i * 2 + e.
        cond = np.asarray(conditional, dtype=float)  # [e, i, j]
        values = cond.transpose(2, 1, 0).reshape(k, 2 * k)
        cpds.append(
            tabular(
                s1,
                k,
                values,
                evidence=[s0, e0],
                evidence_card=[k, 2],
                state_names={s1: labels, s0: labels, e0: [0, 1]},
            )
        )
    if indicator_prior is not None and indicator_noise > 0.0:
        flip = float(indicator_noise)
        for t in (0, 1):
            obs, e = (OBSERVED, t), (INDICATOR, t)
            dbn.add_edge(e, obs)
            cpds.append(
                tabular(
                    obs,
                    2,
                    [[1.0 - flip, flip], [flip, 1.0 - flip]],
                    evidence=[e],
                    evidence_card=[2],
                    state_names={obs: [0, 1], e: [0, 1]},
                )
            )
    dbn.add_cpds(*cpds)
    dbn.check_model()
    return dbn
