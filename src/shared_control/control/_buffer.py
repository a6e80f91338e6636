"""Fixed-size ring buffers of frames: O(1) push, a window copied out only when a layer needs it."""

from __future__ import annotations

import numpy as np

__all__ = ["RingBuffer"]


class RingBuffer:
    """The last ``n_frames`` frames of ``n_channels`` values.

    Parameters
    ----------
    n_frames : int
        Window length in frames.
    n_channels : int
        Values per frame.
    """

    def __init__(self, n_frames: int, n_channels: int) -> None:
        self.n_frames = int(n_frames)
        self.n_channels = int(n_channels)
        self._data = np.zeros((self.n_frames, self.n_channels), dtype=np.float64)
        self._held = np.zeros(self.n_frames, dtype=bool)
        self._pos = 0
        self.n_pushed = 0
        self.n_held = 0

    def clear(self) -> None:
        """Forget every frame."""
        self._data[:] = 0.0
        self._held[:] = False
        self._pos = 0
        self.n_pushed = 0
        self.n_held = 0

    @property
    def full(self) -> bool:
        """Whether a whole window has been pushed."""
        return self.n_pushed >= self.n_frames

    def push(self, frame: np.ndarray, held: bool = False) -> None:
        """Append one frame (``held`` marks a substituted copy of an earlier frame)."""
        p = self._pos
        self._data[p] = frame
        self.n_held += int(held) - int(self._held[p])
        self._held[p] = held
        self._pos = (p + 1) % self.n_frames
        self.n_pushed += 1

    @property
    def last(self) -> np.ndarray:
        """The most recent frame (zeros before the first push)."""
        return self._data[(self._pos - 1) % self.n_frames]

    def window(self) -> np.ndarray:
        """The buffered frames in time order, oldest first, shape ``(n_frames, n_channels)``."""
        p = self._pos
        if p == 0:
            return self._data.copy()
        return np.concatenate((self._data[p:], self._data[:p]))
