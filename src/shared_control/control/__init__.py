"""The streaming shared controller: layers 1-3 integrated over a 20 Hz frame stream.

- :class:`SharedController` is the estimator: parameters, ``fit``, ``adapt``, ``save`` /
  ``load``, ``from_layers``; :meth:`SharedController.session` hands out a
  :class:`ControllerSession`, whose ``step(emg_frame, acc_frame, force_state)`` returns one
  :class:`Decision` per 50 ms frame (the safe actuation and a reason from :data:`REASONS` on
  any fault or low confidence).
- Nested parameter objects of the controller: :class:`FrameTracker` and
  :class:`SegmentTracker` follow the current sub-task, :class:`ADLFilter` and
  :class:`ADLHysteresis` the ADL, :class:`SensorCheck` sets the plausibility limits,
  :class:`ActuationPolicy` stands between the recall and the hand, :class:`RestWatch` finds
  when the user rests between activities.
- :func:`fit_layers` and :class:`FittedLayers`: layers 1-3 fitted and composed through the
  public API of ``recognition``, ``intent`` and ``recall`` (:class:`Layers` is the surface the
  controller reads), shared by controllers that differ only in streaming parameters.
- :func:`replay` streams a recorded trial through a controller or a session.
- :mod:`shared_control.control.offline`: the error correction of a whole recorded trial.
- Constants an export of the streaming rules needs (``shared_control.device``):
  :data:`PROB_FLOOR`, :data:`HELD_FORCE_STATES`, :data:`HOLD_CONFIRM_FRAMES`.

See ``docs/control.md``.
"""

from shared_control.control import offline
from shared_control.control._adl_trackers import ADLFilter, ADLHysteresis
from shared_control.control._controller import SharedController
from shared_control.control._decision import REASONS, Decision
from shared_control.control._filter import PROB_FLOOR
from shared_control.control._fit import fit_layers
from shared_control.control._layers import FittedLayers, Layers
from shared_control.control._policy import HELD_FORCE_STATES, ActuationPolicy
from shared_control.control._replay import replay
from shared_control.control._rest import RestWatch
from shared_control.control._segment_tracker import SegmentTracker
from shared_control.control._sensors import SensorCheck
from shared_control.control._session import ControllerSession
from shared_control.control._trackers import FrameTracker
from shared_control.control._windows import HOLD_CONFIRM_FRAMES

__all__ = [
    "HELD_FORCE_STATES",
    "HOLD_CONFIRM_FRAMES",
    "PROB_FLOOR",
    "REASONS",
    "ADLFilter",
    "ADLHysteresis",
    "ActuationPolicy",
    "ControllerSession",
    "Decision",
    "FittedLayers",
    "FrameTracker",
    "Layers",
    "RestWatch",
    "SegmentTracker",
    "SensorCheck",
    "SharedController",
    "fit_layers",
    "offline",
    "replay",
]
