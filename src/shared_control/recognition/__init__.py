"""Layer 1: recognise the ADL and the last-repetition indicator from EMG (HDC) and the last
sub-task from the accelerometer (MiniRocket / Rocket).

- :class:`HDCClassifier` — scikit-learn HDC classifier of windows ``(n_cases, n_channels,
  n_frames)`` (spatial channel-xor-level encoding, n-grams, prototypes, online ``partial_fit``),
  with :class:`StreamingEncoder` for frame-by-frame use.
- :class:`ADLRecognizer` — ADL from 5 s EMG windows shifted by 2 s, and
  :meth:`ADLRecognizer.predict_last_rep_proba`, the EMG last-repetition indicator.
- :class:`SubtaskClassifier` — sub-task from accelerometer windows ``(n_cases, 3, n_frames)``,
  and :class:`CompiledSubtask`, its run-time form (:meth:`SubtaskClassifier.compile`), with
  :class:`SubtaskStream`, its exact incremental form fed one frame at a time
  (:meth:`CompiledSubtask.stream`).
- :class:`EMGSubtaskClassifier` — the current sub-task from the last EMG frames (a shrunk
  linear discriminant of the mean log-MAV): extra evidence for the streaming controller.
- :class:`ADLStream` — an :class:`ADLRecognizer` fed one EMG frame at a time
  (:meth:`ADLRecognizer.stream`).

Every estimator saves itself as ``to_state() -> (meta, arrays)`` and
``from_state(meta, arrays)`` (see :mod:`shared_control.state`).

See ``docs/recognition.md`` for windowing, parameters and measured accuracy.
"""

from shared_control.recognition._adl import ADLRecognizer, indicator_segments, window_starts
from shared_control.recognition._compiled import FEATURES, CompiledSubtask, derived_channels
from shared_control.recognition._emg_subtask import EMGSubtaskClassifier
from shared_control.recognition._hdc_classifier import ENCODERS, HDCClassifier
from shared_control.recognition._sliding import SubtaskStream
from shared_control.recognition._streaming import ADLStream, StreamingEncoder
from shared_control.recognition._subtask import AUTO_FEATURES, SubtaskClassifier, subtask_windows

__all__ = [
    "AUTO_FEATURES",
    "ENCODERS",
    "FEATURES",
    "ADLRecognizer",
    "ADLStream",
    "CompiledSubtask",
    "EMGSubtaskClassifier",
    "HDCClassifier",
    "StreamingEncoder",
    "SubtaskClassifier",
    "SubtaskStream",
    "derived_channels",
    "indicator_segments",
    "subtask_windows",
    "window_starts",
]
