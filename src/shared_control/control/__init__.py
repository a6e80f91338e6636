"""The streaming shared controller (issue 6): layers 1-3 integrated over a 20 Hz frame stream.

``SharedController.step(emg_frame, acc_frame, force_state)`` returns one :class:`Decision` per
50 ms frame, with the safe actuation and a reason on any fault or low confidence;
``replay(controller, trial)`` streams a recorded trial through it. See ``docs/control.md``.
"""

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
from shared_control.control._replay import replay

__all__ = [
    "DEFAULT_THRESHOLDS",
    "LAYERS",
    "REASONS",
    "Decision",
    "ForwardFilter",
    "HabitContext",
    "LoopHazard",
    "SharedController",
    "filter_predictions",
    "filter_sequence",
    "indicator_posterior",
    "mixed_transition",
    "replay",
    "scaled_likelihood",
]
