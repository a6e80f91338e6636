"""Which frames of a stream run the heavy work: the ADL recognizer and the sub-task classifier."""

from __future__ import annotations

__all__ = ["Schedule"]


class Schedule:
    """The controller's schedule over ``n``, the frames pushed since its windows (re)started.

    Parameters
    ----------
    warmup : int
        Frames before the first ADL recognition.
    window : int
        Length of the controller's windows (frames).
    every : int
        Frames between two sub-task classifications (and two ADL recognitions on a partial
        window).
    adl_every : int
        Frames between two ADL recognitions on full windows.
    """

    def __init__(self, warmup: int, window: int, every: int, adl_every: int) -> None:
        self.warmup, self.window = int(warmup), int(window)
        self.every, self.adl_every = int(every), int(adl_every)

    def adl_frame(self, n: int) -> bool:
        """Whether the frame that brings the stream to ``n`` frames runs the ADL recognizer."""
        if n < self.warmup:
            return False
        if n < self.window:
            return (n - self.warmup) % self.every == 0
        return (n - self.window) % self.adl_every == 0

    def classifier_phase(self, n: int) -> bool:
        """Whether frame ``n`` is on the sub-task classifier's phase: a full window, half a
        period after the EMG indicator's frames."""
        return n >= self.window and (n - self.window) % self.every == self.every // 2

    def classifies(self, n: int) -> bool:
        """Whether frame ``n`` runs the sub-task classifier (its phase, but not an ADL frame:
        one heavy thing per frame)."""
        return self.classifier_phase(n) and not self.adl_frame(n)

    def frames_to_classification(self, n: int) -> int | None:
        """Frames from ``n`` to the next sub-task classification, or None when none comes
        within one period."""
        return next((d for d in range(1, self.every + 1) if self.classifies(n + d)), None)
