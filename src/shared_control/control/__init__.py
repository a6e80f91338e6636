"""The streaming shared controller: layers 1-3 integrated over a 20 Hz frame stream.

- :class:`SharedController` — ``step(emg_frame, acc_frame, force_state)`` returns one
  :class:`Decision` per 50 ms frame, with the safe actuation and a reason on any fault or low
  confidence; ``fit``, ``adapt``, ``save``/``load``, ``from_layers``.
- Trackers (nested parameters of the controller): :class:`FrameTracker` and
  :class:`SegmentTracker` follow the current sub-task, :class:`ADLFilter` and
  :class:`ADLHysteresis` smooth the ADL; :class:`SensorCheck` sets the plausibility limits.
- :func:`fit_layers` and :class:`FittedLayers` — layers 1-3 fitted and composed through the
  public API of ``recognition``, ``intent`` and ``recall`` (:class:`Layers` is the surface).
- :func:`replay` streams a recorded trial through a controller.
- The error-correction filters (:func:`filter_sequence`, :class:`HabitContext`, ...) and the
  trailing windows of a trial (:func:`segment_windows`, ...).

See ``docs/control.md``.
"""

from shared_control.control._adl_trackers import ADLFilter, ADLHysteresis
from shared_control.control._controller import DEFAULT_THRESHOLDS, SharedController
from shared_control.control._decision import LAYERS, REASONS, Decision
from shared_control.control._filter import (
    ForwardFilter,
    HabitContext,
    LoopHazard,
    filter_predictions,
    filter_sequence,
    indicator_posterior,
    mixed_transition,
    scaled_likelihood,
)
from shared_control.control._fit import fit_layers
from shared_control.control._layers import EmgStream, FittedLayers, Layers
from shared_control.control._letgo import letgo_predecessors, letgo_subtasks
from shared_control.control._policy import (
    ActuationPolicy,
    opening_actuations,
    release_subtasks,
    start_actuation,
)
from shared_control.control._replay import replay
from shared_control.control._segment_tracker import SegmentTracker
from shared_control.control._sensors import SensorCheck, SensorRanges
from shared_control.control._session import ControllerSession
from shared_control.control._trackers import AdlView, FrameTracker, Timing
from shared_control.control._windows import (
    CURRENT_STEP_FRAMES,
    HELD_STATES,
    HOLD_CONFIRM_FRAMES,
    acc_window,
    boundary_windows,
    current_windows,
    emg_window,
    held_so_far,
    segment_windows,
)

__all__ = [
    "CURRENT_STEP_FRAMES",
    "DEFAULT_THRESHOLDS",
    "HELD_STATES",
    "HOLD_CONFIRM_FRAMES",
    "LAYERS",
    "REASONS",
    "ADLFilter",
    "ADLHysteresis",
    "ActuationPolicy",
    "AdlView",
    "ControllerSession",
    "Decision",
    "EmgStream",
    "FittedLayers",
    "ForwardFilter",
    "FrameTracker",
    "HabitContext",
    "Layers",
    "LoopHazard",
    "SegmentTracker",
    "SensorCheck",
    "SensorRanges",
    "SharedController",
    "Timing",
    "acc_window",
    "boundary_windows",
    "current_windows",
    "emg_window",
    "filter_predictions",
    "filter_sequence",
    "fit_layers",
    "held_so_far",
    "indicator_posterior",
    "letgo_predecessors",
    "letgo_subtasks",
    "mixed_transition",
    "opening_actuations",
    "release_subtasks",
    "replay",
    "scaled_likelihood",
    "segment_windows",
    "start_actuation",
]
