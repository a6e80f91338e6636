"""Let-go sub-tasks: where the hand opens on an object it holds, and the force evidence there.

The force states of the training frames come from a hand that let go by itself as the release
began; a prosthesis grips until the controller opens it. ``FrameTracker(own_grip=)`` uses
:func:`own_grip_force` so that a grip does not rule the release out (docs/control.md).
"""

from __future__ import annotations

import numpy as np

from shared_control.data import FORCE_STATES

#: Columns of the held force states in ``data.FORCE_STATES`` (the force likelihood's columns).
_HELD_COLUMNS = tuple(FORCE_STATES.index(s) for s in ("slipping", "gripping"))


def letgo_predecessors(opens, t0, t1, force) -> np.ndarray:
    """For each sub-task, the held sub-task it lets go after (-1: not a let-go sub-task).

    The same rule as :func:`letgo_subtasks` (which is ``letgo_predecessors(...) >= 0``): the
    DBN's most likely predecessor of an opening sub-task, when it holds the object.
    """
    opens = np.asarray(opens, dtype=bool)
    move = 0.5 * (np.asarray(t0, dtype=np.float64) + np.asarray(t1, dtype=np.float64))
    np.fill_diagonal(move, 0.0)
    held = np.asarray(force, dtype=np.float64)[:, list(_HELD_COLUMNS)].sum(axis=1)
    out = np.full(opens.size, -1, dtype=np.intp)
    for i in np.flatnonzero(opens):
        p = int(np.argmax(move[:, i]))
        if move[p, i] >= 0.25 and not opens[p] and held[p] > 0.5:
            out[i] = p
    return out


def letgo_subtasks(opens, t0, t1, force) -> np.ndarray:
    """The sub-tasks in which the hand lets go of an object it holds.

    Sub-task ``s`` is a let-go sub-task when the profile opens the hand in it on a gripping
    contact (``opens[s]``) and it usually follows a sub-task that holds: the DBN's most likely
    predecessor ``p`` (the largest ``P(s | p)`` of the average of ``t0`` and ``t1``, ``p != s``)
    moves on to ``s`` with probability at least 0.25, does not open on a grip, and spends more
    than half of its training frames in a held force state. ``release_comb`` after
    ``place_comb`` is one; ``reach_comb`` (which opens whatever the force, after nothing
    held) is not.

    Parameters
    ----------
    opens : sequence of bool, length n
    t0, t1 : (n, n) array
        The DBN's transitions given indicator 0 and 1 (rows: from).
    force : (n, n_force_states) array
        ``P(force state | sub-task)``, columns ordered like ``data.FORCE_STATES``.

    Returns
    -------
    (n,) bool ndarray
    """
    return letgo_predecessors(opens, t0, t1, force) >= 0


def own_grip_force(force: np.ndarray | None, letgo: np.ndarray | None,
                   q: float) -> np.ndarray | None:
    """``force`` (``P(force state | sub-task)``) with the held states of the ``letgo``
    sub-tasks raised to ``P ** (1 - q) * P_max ** q`` (``FrameTracker(own_grip=q)``)."""
    f, go = force, letgo
    if f is None or go is None or q <= 0.0 or not go.any() or go.all():
        return f
    f = np.array(f, dtype=np.float64)
    cols = list(_HELD_COLUMNS)
    top = f[~go][:, cols].max(axis=0)
    own = f[np.ix_(go, cols)]
    f[np.ix_(go, cols)] = np.maximum(own, own ** (1.0 - q) * top ** q)
    return f
