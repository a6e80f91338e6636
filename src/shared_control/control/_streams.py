"""The accelerometer classifiers of the current ADL, fed frame by frame.

Each ADL has its own sub-task classifier and recent-motion classifier (their own kernels), so
their streams are made up front, one pair per ADL (making one costs milliseconds, an ADL
switch must not); on a switch the new ADL's pair is refilled from the controller's ring
buffer. Streams are exact: a query gives what a whole-window transform of the same frames
gives.
"""

from __future__ import annotations

import numpy as np

from shared_control.control._buffer import RingBuffer

__all__ = ["AdlStreams"]


class AdlStreams:
    """The streams of the current ADL (``sub``, and ``recent``: None where the layers have
    no recent-motion classifier).

    Parameters
    ----------
    layers : Layers
        Fitted layers (``recent_subtask_stream`` is None for an ADL without the
        recent-motion classifier).
    adls : sequence of str
    query_every : int
        Frames between two queries (the sub-task classifier's period).
    sub_window : int
        Window of the sub-task classifier, frames.
    """

    def __init__(self, layers, adls, query_every: int, sub_window: int) -> None:
        self._layers = layers
        self._every = int(query_every)
        self._sub_window = int(sub_window)
        self._sub = {a: layers.subtask_stream(a, self._every) for a in adls}
        self._recent = {a: layers.recent_subtask_stream(a, self._every) for a in adls}
        self._recent_window = int(layers.recent_window_frames or 0)
        self.sub = None
        self.recent = None

    def clear(self) -> None:
        """No current ADL."""
        self.sub = self.recent = None

    def switch(self, adl: str, ring: RingBuffer, next_query_in: int | None = None) -> None:
        """Make ``adl``'s streams current, filled with the newest frames of ``ring``; their
        next query comes ``next_query_in`` frames later (default: one period)."""
        st = self._sub.get(adl)
        if st is None:
            st = self._sub[adl] = self._layers.subtask_stream(adl, self._every)
        self.sub = _refill(st, ring, self._sub_window, next_query_in)
        st = self._recent.get(adl)
        self.recent = None if st is None else _refill(st, ring, self._recent_window,
                                                      next_query_in)

    def push(self, acc: np.ndarray, prepare: bool = True) -> None:
        """One accelerometer frame ``(3,)`` into the current streams (``prepare=False``: leave
        their share of the next query to the next frame, ``SubtaskStream.push``)."""
        if self.sub is not None:  # None before the first ADL
            self.sub.push(acc, prepare)
        if self.recent is not None:
            self.recent.push(acc, prepare)


def _refill(st, ring: RingBuffer, window: int, next_query_in: int | None):
    n = min(ring.n_pushed, window)
    if n:
        st.fill(ring.window()[-n:], next_query_in)
    else:
        st.reset()
    return st
