"""Checks of what the fitted layers are built from: training trials and saved state fields."""

from __future__ import annotations

import numpy as np

from shared_control import state
from shared_control.errors import DataFormatError, ModelFormatError, UnknownLabelError

__all__ = ["check_trials", "count_tables", "float_list", "nested_models"]


def float_list(meta, key: str, n: int, *, low: float = 0.0, high: float = 1e7,
               field: str = "") -> np.ndarray:
    """``meta[key]`` as ``n`` finite numbers in ``[low, high]`` (``field``: the name of the
    state field ``meta`` is, for the messages)."""
    v = meta.get(key)
    key = f"{field}.{key}" if field else key
    if not isinstance(v, list):
        raise ModelFormatError(f"state field {key!r}: expected a list of {n} numbers")
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelFormatError(f"state field {key!r}: expected {n} numbers") from None
    if a.shape != (n,) or not np.isfinite(a).all() or (a < low).any() or (a > high).any():
        raise ModelFormatError(f"state field {key!r}: expected {n} numbers in [{low}, {high:g}]")
    return a


def count_tables(meta: dict, name: str, adls) -> dict[str, np.ndarray]:
    """Per-ADL tables of counts of an optional state field (shapes are checked by the
    constructor)."""
    out = {}
    for adl, v in state.check_field(meta, name, dict, optional=True, default={}).items():
        if adl not in adls or not isinstance(v, list):
            raise ModelFormatError(f"state field '{name}': bad entry {adl!r}")
        try:
            out[adl] = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ModelFormatError(f"state field '{name}.{adl}': expected a table of "
                                   "counts") from None
    return out


def nested_models(meta: dict, arrays: dict, name: str, adls, cls) -> dict:
    """Per-ADL estimators of an optional state field ``{adl: prefix}`` (each nested under
    its prefix, rebuilt with ``cls.from_state``)."""
    out = {}
    for adl, key in state.check_field(meta, name, dict, optional=True, default={}).items():
        if adl not in adls or not isinstance(key, str) or "/" in key or not key:
            raise ModelFormatError(f"state field '{name}': bad entry {adl!r}")
        out[adl] = cls.from_state(*state.unnest(key, meta, arrays))
    return out


def check_trials(trials: list, profile, window_frames: int) -> None:
    if not trials:
        raise DataFormatError("the dataset has no trials")
    known = set(profile.adls)
    for t in trials:
        where = f"trial {t.subject}/{t.adl}/{t.trial}"
        if t.adl not in known:
            raise UnknownLabelError(f"{where}: ADL {t.adl!r} is not in profile {profile.name!r}")
        bad = sorted({str(s) for s in np.unique(t.subtask)} - set(profile.subtasks(t.adl)))
        if bad:
            raise UnknownLabelError(f"{where}: sub-tasks {bad} are not in the profile's "
                                    f"{t.adl!r}")
        if t.n_frames < window_frames:
            raise DataFormatError(f"{where}: {t.n_frames} frames; fitting needs at least "
                                  f"{window_frames} (the window, window_frames)")
    n_ch = {int(t.emg.shape[1]) for t in trials}
    if len(n_ch) > 1:
        raise DataFormatError(f"the trials have different EMG channel counts {sorted(n_ch)}")
    rates = {float(t.frame_rate_hz) for t in trials}
    if len(rates) > 1:
        raise DataFormatError(f"the trials have different frame rates {sorted(rates)} Hz")


