"""Offline error correction of a recorded trial: the paper's integration (Fig. 4b) and ours.

The streaming controller corrects as it goes (:class:`~shared_control.control.FrameTracker`);
these tools correct a whole recorded sequence of segment classifications at once, as the
integration experiment (``experiments.integration``) compares with the paper's uncorrected
pipeline:

- :func:`segment_windows`: the accelerometer windows ending at each segment of a trial, as
  the sub-task classifier sees them;
- :func:`filter_sequence`: a forward filter over those classifications with the ADL's DBN;
- :class:`HabitContext`: the user's second-order habits of the training trials, which the
  filter can follow.
"""

from shared_control.control._filter import HabitContext, filter_sequence
from shared_control.control._windows import segment_windows

__all__ = ["HabitContext", "filter_sequence", "segment_windows"]
