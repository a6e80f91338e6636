"""The force state of the hand from fingertip pressure.

Per frame the estimator reads the mean pressure of each sensed digit (N) and its rate of
change since the previous frame (N/s):

- ``no_contact`` when every digit is below ``touch_n``;
- ``slipping`` when a digit in contact loses pressure faster than ``slip_rate_n_s`` (N/s)
  while the hand's largest pressure is still above ``touch_n``;
- ``gripping`` when the largest pressure reaches ``grip_n``;
- ``touch`` otherwise.

The thresholds are calibrated per user (:meth:`ForceStateEstimator.calibrate`: pressure at rest
and during a firm grip) and saved as a small JSON file beside the model
(:func:`default_path`), never inside it.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from shared_control.errors import DataFormatError
from shared_control.state import read_regular

__all__ = ["FORCE_FILE_FORMAT", "ForceStateEstimator", "default_path"]

FORCE_FILE_FORMAT = "shared-control-force-estimator"
_MAX_BYTES = 64 * 1024


def default_path(model_dir: str | os.PathLike[str]) -> Path:
    """Where the calibration of a model lives: ``MODEL.force.json`` beside the folder."""
    p = Path(model_dir)
    return p.with_name(p.name + ".force.json")


class ForceStateEstimator:
    """No contact / touch / slipping / gripping from fingertip pressure.

    Parameters
    ----------
    touch_n : float
        Pressure (N) above which a digit is in contact (> 0).
    grip_n : float
        Largest pressure (N) from which the hand grips (> ``touch_n``).
    slip_rate_n_s : float
        Fall of a digit's pressure (N/s, > 0) that marks a slip.
    frame_rate_hz : float
        Frames per second (the rate is computed between consecutive frames).
    """

    def __init__(self, touch_n: float = 0.5, grip_n: float = 4.0, slip_rate_n_s: float = 10.0,
                 frame_rate_hz: float = 20.0) -> None:
        vals = {"touch_n": touch_n, "grip_n": grip_n, "slip_rate_n_s": slip_rate_n_s,
                "frame_rate_hz": frame_rate_hz}
        for k, v in vals.items():
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"{k} must be a positive finite number, got {v!r}")
        if grip_n <= touch_n:
            raise ValueError(f"grip_n ({grip_n}) must be above touch_n ({touch_n})")
        self.touch_n, self.grip_n = float(touch_n), float(grip_n)
        self.slip_rate_n_s, self.frame_rate_hz = float(slip_rate_n_s), float(frame_rate_hz)
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame."""
        self._last: np.ndarray | None = None

    def __call__(self, pressure: Any) -> str:
        """The force state after one frame's mean pressure.

        Parameters
        ----------
        pressure : array_like, shape (n_digits,)
            Mean pressure of each digit over the frame, N. A non-finite value makes the frame
            ``invalid`` (the controller then decides the safe actuation).

        Returns
        -------
        str
            A name from ``FORCE_STATES``, or ``"invalid"``.
        """
        p = np.asarray(pressure, dtype=np.float64).ravel()
        if p.size == 0 or not np.isfinite(p).all():
            self._last = None
            return "invalid"
        last, self._last = self._last, p
        top = float(p.max())
        if top < self.touch_n:
            return "no_contact"
        if last is not None and last.shape == p.shape:
            fall = (last - p) * self.frame_rate_hz
            if bool(((last >= self.touch_n) & (fall > self.slip_rate_n_s)).any()):
                return "slipping"
        return "gripping" if top >= self.grip_n else "touch"

    # ------------------------------------------------------------------ calibration
    @classmethod
    def calibrate(cls, rest: Any, grip: Any, frame_rate_hz: float = 20.0) -> ForceStateEstimator:
        """Thresholds from pressure frames at rest and during a firm grip.

        ``touch_n`` lies above the rest noise (mean + 6 standard deviations of the largest
        digit, at least 0.05 N); ``grip_n`` at half the 90th percentile of the largest digit
        during the grip phase (the user may take a moment to close the hand);
        ``slip_rate_n_s`` at the fall from ``grip_n`` to ``touch_n`` within 0.25 s.

        Parameters
        ----------
        rest, grip : array_like, shape (n_frames, n_digits)
            Mean pressure per frame, N (at least 10 frames each).
        frame_rate_hz : float
            Frames per second.

        Raises
        ------
        ValueError
            Too few frames, non-finite values, or a grip not clearly above rest.
        """
        r, g = (np.asarray(a, dtype=np.float64) for a in (rest, grip))
        for name, a in (("rest", r), ("grip", g)):
            if a.ndim != 2 or a.shape[0] < 10 or not np.isfinite(a).all():
                raise ValueError(f"{name}: need at least 10 finite frames (n_frames, n_digits), "
                                 f"got shape {a.shape}")
        r_top, g_top = r.max(axis=1), g.max(axis=1)
        touch = max(0.05, float(r_top.mean() + 6.0 * r_top.std()))
        grip_n = 0.5 * float(np.percentile(g_top, 90))
        if grip_n <= 1.5 * touch:
            raise ValueError(f"the grip ({2 * grip_n:.3g} N) is not clearly above rest "
                             f"(touch threshold {touch:.3g} N): grip harder or check the sensors")
        return cls(touch, grip_n, (grip_n - touch) / 0.25, frame_rate_hz)

    # ------------------------------------------------------------------ file
    def to_dict(self) -> dict[str, Any]:
        """The JSON form."""
        return {"format": FORCE_FILE_FORMAT, "version": 1, "touch_n": self.touch_n,
                "grip_n": self.grip_n, "slip_rate_n_s": self.slip_rate_n_s,
                "frame_rate_hz": self.frame_rate_hz}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the calibration (JSON) atomically."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ForceStateEstimator:
        """Read a calibration written by :meth:`save`.

        Raises
        ------
        DataFormatError
            Naming the file and the field.
        """
        path = Path(path)
        try:
            raw = read_regular(path, _MAX_BYTES, error=DataFormatError)  # a FIFO would block
            if len(raw) > _MAX_BYTES:
                raise DataFormatError(f"{path}: larger than {_MAX_BYTES} bytes; not a calibration")
            doc = json.loads(raw.decode("utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise DataFormatError(f"{path}: unreadable calibration ({exc})") from None
        if not isinstance(doc, dict) or doc.get("format") != FORCE_FILE_FORMAT:
            raise DataFormatError(f"{path}: not a force-state calibration (format "
                                  f"{FORCE_FILE_FORMAT!r} expected)")
        if doc.get("version") != 1:
            raise DataFormatError(f"{path}: version {doc.get('version')!r} is not supported")
        try:
            return cls(doc.get("touch_n"), doc.get("grip_n"), doc.get("slip_rate_n_s"),
                       doc.get("frame_rate_hz"))
        except ValueError as exc:
            raise DataFormatError(f"{path}: {exc}") from None
