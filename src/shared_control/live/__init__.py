"""Live sessions: sensor streams (Lab Streaming Layer) -> frames -> controller -> hand, recorded.

- :class:`FrameAssembler` cuts timestamped samples into the model's frames on their LSL
  timestamps (raw EMG through :func:`shared_control.data.mav`, the offline front end);
- :func:`open_stream` finds an LSL stream by name or type and checks it against the model
  (:class:`StreamError` naming the stream and both counts on a mismatch); :class:`TrialPublisher`
  publishes a stored trial as LSL outlets (``shared-control stream``);
- :class:`LiveRunner` drives ``ControllerSession.step`` frame by frame and the hand
  (:class:`NoHand`, :class:`SimHand`, :class:`Rob0142Hand`), with the fault handling of
  ``docs/live.md``;
- :class:`Recorder` writes the session while it runs (a dataset file and its ``.live.h5``
  sidecar); :func:`load_recording` and :func:`replay_recording` read it back;
- :class:`ForceStateEstimator`: the force state from fingertip pressure, calibrated per user.

``pylsl`` is needed to open streams; rerun-sdk (extra ``view``) for ``--view``. See
``docs/live.md``.
"""

from shared_control.live._force import ForceStateEstimator, default_path
from shared_control.live._frames import ClockJump, Frame, FrameAssembler, StreamLayout
from shared_control.live._hands import NoHand, Rob0142Hand, SimHand, make_hand
from shared_control.live._loop import LiveOptions, LiveRunner, LiveSummary
from shared_control.live._lsl import (
    PRESSURE_LEVELS_N,
    InputStream,
    MarkerStream,
    StreamError,
    TrialPublisher,
    open_markers,
    open_stream,
    pressure_of,
)
from shared_control.live._record import (
    LIVE_FORMAT,
    LiveRecording,
    Recorder,
    load_recording,
    replay_recording,
    sidecar_path,
)
from shared_control.live._view import LiveView, check_rerun

__all__ = [
    "LIVE_FORMAT",
    "PRESSURE_LEVELS_N",
    "ClockJump",
    "ForceStateEstimator",
    "Frame",
    "FrameAssembler",
    "InputStream",
    "LiveOptions",
    "LiveRecording",
    "LiveRunner",
    "LiveSummary",
    "LiveView",
    "MarkerStream",
    "NoHand",
    "Recorder",
    "Rob0142Hand",
    "SimHand",
    "StreamError",
    "StreamLayout",
    "TrialPublisher",
    "check_rerun",
    "default_path",
    "load_recording",
    "make_hand",
    "open_markers",
    "open_stream",
    "pressure_of",
    "replay_recording",
    "sidecar_path",
]
