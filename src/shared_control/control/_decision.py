"""The per-frame output of the shared controller and the fail-safe reasons it can carry."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LAYERS", "REASONS", "WARNINGS", "Decision"]

#: Layers whose confidence is checked against a threshold, in pipeline order.
LAYERS = ("adl", "subtask", "intent", "recall")

#: Every reason a decision can fall back to the safe actuation, with what it means.
#: ``docs/control.md`` has the same table; ``tests/control`` checks both stay in sync.
REASONS: dict[str, str] = {
    "warming_up": "fewer than warmup_frames (20 frames, 1 s) seen since start, reset or a "
                  "long gap",
    "bad_emg": "EMG frame is not a real 1-D array of the trained channel count (wrong length, "
               "complex, masked, text, overflowing numbers)",
    "nan_emg": "EMG frame contains NaN or infinity",
    "implausible_emg": "EMG below zero or above 5x the fitted EMG value, or a channel whose 0.5 s "
                       "mean is above 2x its fitted top (SensorCheck)",
    "stuck_emg": "EMG frozen (4 bit-identical frames in a row), exactly zero, or a channel "
                 "whose spread over 0.5 s is below 0.05 of its fitted one (SensorCheck)",
    "dead_channel": "1 or 2 EMG channels dead (0.5 s mean below 0.1 of the channel's fitted "
                    "floor): a warning, the controller acts without them (not safe)",
    "dead_emg": "more than 2 EMG channels dead",
    "saturated_emg": "an EMG channel pinned at or above its fitted top with little spread",
    "emg_pattern": "the 0.5 s EMG pattern over the channels is far from every training "
                   "window's (noise in place of EMG, a permuted array)",
    "emg_placement": "the EMG array sits elsewhere on the arm (reversed, shifted, permuted, or "
                     "put on in another place): 28 of the last 30 0.5 s windows of clear "
                     "activity have a shape far from every training window's (until 3 are "
                     "back within 0.8 of the limit); refit on the new placement",
    "emg_gain": "every EMG channel louder than in training for good (an amplifier gain set "
                "too high): the median over the channels of the 2 s level over the typical "
                "one above its fitted limit for 10 frames of clear activity in a row, or "
                "every channel multiplied at once in one frame; calibrate the gain or refit",
    "bad_acc": "accelerometer frame is not a real 1-D array of 3 axes",
    "nan_acc": "accelerometer frame contains NaN or infinity",
    "implausible_acc": "accelerometer beyond max(8 g, 3x the training range) or a frame-to-frame "
                       "jump beyond 3x the largest training one (SensorCheck)",
    "acc_gravity": "the 0.5 s mean acceleration magnitude outside the training span (no "
                   "gravity, or a gain fault)",
    "stuck_acc": "an accelerometer axis frozen over 0.5 s",
    "acc_posture": "the 0.5 s mean acceleration points more than 30 degrees from every "
                   "training posture (a flipped axis)",
    "acc_mounting": "the accelerometer's axes swapped or turned (mounted or wired wrongly): "
                    "the posture at the stream's start or over the last 2 s of rest is more "
                    "than 40 degrees from the training trials' start posture and within 10 "
                    "degrees of it seen through such a mounting, or a stream that begins with "
                    "an activity starts nearer such an image within 40 degrees (a y/z swap) "
                    "than the start posture by 3 degrees, or the reading turned in one "
                    "frame into such an image of itself (until a rest back within 40 degrees, "
                    "a step back, or reset); mount the sensor as in training or refit",
    "unknown_force_state": "force state is not one of the profile's FORCE_STATES",
    "bad_timestamp": "timestamp is not a finite number (or beyond 1e12 s), or jumps forward by a "
                     "window or more without the next frame following it",
    "stale_frame": "timestamp does not increase (repeated or out-of-order frame)",
    "missing_frames": "gap between timestamps longer than 2 frame periods",
    "degraded_window": "too many held (substituted) frames inside the current window",
    "no_subtask": "no ADL recognised yet since the windows (re)started, so no sub-task",
    "protect_grip": "the hand holds an object (slipping / gripping) and the recalled actuation "
                    "would open it outside a confident release sub-task (ActuationPolicy)",
    "low_confidence": "a layer's confidence is below its threshold (see Decision.unsure)",
}


#: Reasons that flag a degraded sensor the controller acts through: a decision with only
#: these is not ``safe``.
WARNINGS = ("dead_channel",)


@dataclass(frozen=True, slots=True)
class Decision:
    """What the controller decided for one 50 ms frame.

    Attributes
    ----------
    frame : int
        Index of the frame since the controller started or was reset (0-based, counts every
        call to ``step`` including faulty frames).
    actuation : str
        The actuation to send to the hand; the profile's safe actuation when ``safe``, except
        while warming up with nothing in the hand (reason ``warming_up`` alone, force state
        ``no_contact``), when ``ActuationPolicy`` sends the start actuation.
    safe : bool
        True when the safe actuation was chosen instead of the recalled one.
    reason : str
        Keys of :data:`REASONS` joined by ``+``: why the safe actuation was sent when
        ``safe``; when not ``safe``, empty or only warnings (``WARNINGS``: a degraded sensor
        the controller acts through, ``dead_channel``).
    adl : str or None
        The recognised ADL (None before the first recognition).
    last_subtask : str or None
        The recognised previous sub-task (layer 1, after error correction when enabled).
    subtask : str or None
        The predicted current sub-task (layer 2, filtered when correction is enabled).
    recalled_actuation : str or None
        Layer 3's answer for ``(adl, subtask, force_state)`` even when overridden by ``safe``.
    force_state : str or None
        The force state given to ``step`` when valid, else None.
    adl_confidence, subtask_confidence, intent_confidence, recall_confidence : float
        Per-layer confidence in [0, 1] (0 when the layer has not produced an output yet):
        ADL posterior of the chosen ADL, classifier posterior of the recognised sub-task,
        probability of the predicted sub-task, recall confidence.
    confidence : float
        Overall confidence: the product of the four layer confidences (the probability that the
        whole chain is right if the layers erred independently).
    unsure : tuple of str
        Layers (names in :data:`LAYERS`) whose confidence is below their threshold.
    timestamp_s : float or None
        The timestamp passed to ``step`` (seconds), if any.
    resting : bool
        The user rests between activities (``RestWatch``): the profile's ``rest_actuation``
        is sent and no ADL is tracked.
    """

    frame: int
    actuation: str
    safe: bool
    reason: str = ""
    adl: str | None = None
    last_subtask: str | None = None
    subtask: str | None = None
    recalled_actuation: str | None = None
    force_state: str | None = None
    adl_confidence: float = 0.0
    subtask_confidence: float = 0.0
    intent_confidence: float = 0.0
    recall_confidence: float = 0.0
    confidence: float = 0.0
    unsure: tuple[str, ...] = ()
    timestamp_s: float | None = None
    resting: bool = False

    @property
    def reasons(self) -> tuple[str, ...]:
        """The individual fail-safe reasons (empty when not ``safe``)."""
        return tuple(self.reason.split("+")) if self.reason else ()

    def to_dict(self) -> dict:
        """Plain JSON-serialisable form (for logs and the CLI)."""
        return {name: getattr(self, name) for name in self.__slots__} | {
            "unsure": list(self.unsure)
        }
