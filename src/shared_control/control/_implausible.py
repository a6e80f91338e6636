"""Training frames no sensor can give, held before any layer sees them."""

from __future__ import annotations

import warnings

import numpy as np

from shared_control.control._sensors import ACC_MAX_G, EMG_MAX_MV
from shared_control.data import Trial
from shared_control.errors import DataFormatError

__all__ = ["hold_implausible"]

#: Implausible frames a warning lists before "and N more".
_WARN_FRAMES = 5


def hold_implausible(trials: list) -> list:
    """The trials with every physically implausible frame replaced by the last plausible one.

    Implausible: a non-finite value, negative EMG, EMG above ``EMG_MAX_MV`` (10 mV) or an
    accelerometer axis beyond ``ACC_MAX_G`` (16 g); such a frame (a glitch of 1e300 in one
    sample) would reach the HDC encoder's channel ranges and MiniRocket's features. A live
    session rejects the same frames and holds the last good one in the windows, so the
    layers are trained as they will run. Leading implausible frames take the first
    plausible one. Each trial with such frames gives one ``UserWarning`` naming it and them.

    Parameters
    ----------
    trials : list of Trial

    Returns
    -------
    list of Trial
        The same objects where nothing was implausible, copies (without raw signals) where
        frames were held.

    Raises
    ------
    DataFormatError
        For a trial without a single plausible frame, naming it.
    """
    out = []
    for t in trials:
        emg = np.asarray(t.emg, dtype=np.float64)
        acc = np.asarray(t.acc, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            ok = (np.isfinite(emg).all(axis=1) & np.isfinite(acc).all(axis=1)
                  & (emg >= 0.0).all(axis=1) & (emg <= EMG_MAX_MV).all(axis=1)
                  & (np.abs(acc) <= ACC_MAX_G).all(axis=1))
        if ok.all():
            out.append(t)
            continue
        bad = np.flatnonzero(~ok)
        if len(bad) == len(ok):
            raise DataFormatError(f"trial {t.id}: no plausible frame (every frame is "
                                  f"non-finite, has negative EMG, EMG above {EMG_MAX_MV:g} mV "
                                  f"or |acc| above {ACC_MAX_G:g} g)")
        # index of the last plausible frame at or before each frame (the first one before it)
        src = np.maximum.accumulate(np.where(ok, np.arange(len(ok)), -1))
        src[src < 0] = int(np.flatnonzero(ok)[0])
        shown = ", ".join(str(int(i)) for i in bad[:_WARN_FRAMES])
        more = f" and {len(bad) - _WARN_FRAMES} more" if len(bad) > _WARN_FRAMES else ""
        warnings.warn(f"trial {t.id}: {len(bad)} implausible frame(s) (non-finite, negative "
                      f"EMG, EMG above {EMG_MAX_MV:g} mV or |acc| above {ACC_MAX_G:g} g): "
                      f"frame {shown}{more}; the layers are fitted with the last plausible "
                      "frame in their place, as a live session holds it", UserWarning,
                      stacklevel=3)
        out.append(Trial(t.subject, t.adl, t.trial, emg[src], acc[src], t.subtask, t.segment,
                         t.force_state, t.last_rep, t.frame_rate_hz))
    return out
