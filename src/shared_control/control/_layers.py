"""The narrow interface the streaming controller needs from layers 1-3.

The controller never calls the estimators of ``recognition``, ``intent`` and ``recall`` directly:
it talks to a :class:`Layers` object (built from the fitted estimators by
:mod:`shared_control.control._adapters`, or a small fake in the tests). Keeping this surface
small lets the fail-safe and scheduling logic be tested without training anything, and lets
the adapters absorb API differences of the layers.

Every sub-task vector is ordered like ``profile.subtasks(adl)``; every ADL vector like
``Layers.adls``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

__all__ = ["EmgStream", "Layers"]


class EmgStream(Protocol):
    """Per-stream EMG state of layer 1 (the ADL recognizer and the last-repetition indicator).

    ``push`` is called once per frame and must be cheap (an incremental encoder); the queries
    are called on the controller's schedule.
    """

    def reset(self) -> None:
        """Forget every frame."""

    def push(self, frame: np.ndarray) -> None:
        """Add one EMG frame ``(n_channels,)`` and drop the one that left the window."""

    def adl_proba(self) -> np.ndarray:
        """Posterior over ``Layers.adls`` for the current window, shape ``(n_adls,)``."""

    def indicator_states(self, adl: str) -> np.ndarray:
        """For each sub-task of ``adl``: the probability that the segment ending now, if it is
        that sub-task, is the last repetition of its loop (0 for sub-tasks that never recur)."""


class Layers(Protocol):
    """Fitted layers 1-3 seen through what the controller needs."""

    adls: tuple[str, ...]
    n_emg_channels: int
    #: Length of the trailing accelerometer window given to the sub-task classifier (frames).
    subtask_window_frames: int

    def emg_stream(self, window_frames: int) -> EmgStream:
        """A fresh :class:`EmgStream` over windows of ``window_frames`` frames."""

    def subtask_proba(self, adl: str, acc_window: np.ndarray) -> np.ndarray:
        """Sub-task posterior of one accelerometer window ``(n_frames, 3)`` given the ADL."""

    def duration(self, adl: str) -> np.ndarray:
        """Mean duration of each sub-task of the ADL in the training data, frames."""

    def class_prior(self, adl: str) -> np.ndarray:
        """Training class prior of the sub-task classifier (for scaled likelihoods)."""

    def initial(self, adl: str) -> np.ndarray:
        """Distribution of the first sub-task of the ADL."""

    def loop_hazard(self, adl: str):
        """The ADL's :class:`~shared_control.control._filter.LoopHazard` (None without loops)."""

    def indicator_prior(self, adl: str) -> np.ndarray:
        """``P(indicator = 1 | sub-task)`` of the DBN (how often each sub-task is a last one)."""

    def transition(self, adl: str, indicator: float) -> np.ndarray:
        """``T[i, j] = P(next = j | previous = i)`` for an indicator probability in [0, 1]."""

    def recall(self, adl: str, subtask: str, force_state: str) -> tuple[str, float]:
        """Layer 3: the actuation and its confidence."""
