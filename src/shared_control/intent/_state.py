"""The saved state of :class:`~shared_control.intent.IntentModel` (``to_state`` / ``from_state``).

The state holds the fitted *counts*, not the probabilities: :func:`model_from_state` recompiles
the tables from them, so a saved model cannot carry tables that disagree with its counts.

``meta``::

    {"type": "IntentModel", "version": 1,
     "params": {alpha, use_indicator, duration_aware, duration_model, duration_penalty,
                indicator_noise, unknown_subtask},
     "adls": [{"name": str, "labels": [str, ...], "n_sequences": int}, ...]}

``arrays`` (``i`` the position of the ADL in ``meta["adls"]``, ``K`` its number of labels)::

    adl{i}/first_counts       int64 (K,)        sub-task of segment 0
    adl{i}/transition_counts  int64 (2, K, K)   [e, i, j] transitions with indicator e
    adl{i}/visit_counts       int64 (K, M, 2)   [i, k - 1, z] steps from the k-th visit of i
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shared_control.errors import ModelFormatError
from shared_control.intent._checks import DURATION_MODELS, MAX_SMOOTHING, UNKNOWN_POLICIES
from shared_control.intent._tables import AdlTables
from shared_control.state import (
    StateDict,
    check_array,
    check_field,
    check_keys,
    check_type,
)

__all__ = ["MAX_COUNT", "STATE_VERSION", "model_from_state", "model_to_state"]

STATE_VERSION = 1
#: Largest count a saved table may hold (a corpus of a billion segments is far beyond use).
MAX_COUNT = 10**9
_ADL_KEYS = ("name", "labels", "n_sequences")
_ARRAYS = ("first_counts", "transition_counts", "visit_counts")


def model_to_state(model: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(meta, arrays)`` of a fitted model (see the module docstring)."""
    tables = model._check_fitted()
    meta: dict[str, Any] = {
        "type": "IntentModel",
        "version": STATE_VERSION,
        "params": dict(model.get_params()),
        "adls": [],
    }
    arrays: dict[str, np.ndarray] = {}
    for i, (adl, tab) in enumerate(tables.items()):
        meta["adls"].append(
            {"name": adl, "labels": list(tab.labels), "n_sequences": int(model.n_sequences_[adl])}
        )
        arrays[f"adl{i}/first_counts"] = np.rint(tab.first_counts).astype(np.int64)
        arrays[f"adl{i}/transition_counts"] = np.rint(tab.trans_counts).astype(np.int64)
        arrays[f"adl{i}/visit_counts"] = np.rint(tab.visit_counts).astype(np.int64)
    return meta, arrays


def _fail(container: Any, key: str, problem: str) -> ModelFormatError:
    return ModelFormatError(f"state field '{getattr(container, 'path', '')}{key}': {problem}")


def _params(cls: type, meta: Mapping[str, Any]) -> dict[str, Any]:
    raw = check_field(meta, "params", dict)
    params = StateDict(raw, path=getattr(meta, "path", "") + "params/")
    names = sorted(cls().get_params())
    for key in params:
        if key not in names:
            raise _fail(params, str(key), f"unknown parameter (allowed: {', '.join(names)})")
    out = {
        "alpha": check_field(params, "alpha", float, low=0.0, high=MAX_SMOOTHING),
        "use_indicator": check_field(params, "use_indicator", bool),
        "duration_aware": check_field(params, "duration_aware", bool),
        "duration_model": check_field(params, "duration_model", str, choices=DURATION_MODELS),
        "duration_penalty": check_field(
            params, "duration_penalty", float, low=0.0, high=MAX_SMOOTHING
        ),
        "indicator_noise": check_field(params, "indicator_noise", float, low=0.0, high=0.5),
        "unknown_subtask": check_field(params, "unknown_subtask", str, choices=UNKNOWN_POLICIES),
    }
    if out["indicator_noise"] >= 0.5:
        raise _fail(params, "indicator_noise", f"must be < 0.5, got {out['indicator_noise']}")
    return out


def _labels(entry: Mapping[str, Any]) -> tuple[str, ...]:
    labels = check_field(entry, "labels", list)
    if not labels or not all(isinstance(s, str) and s for s in labels):
        raise _fail(entry, "labels", "must be a non-empty list of non-empty strings")
    if len(set(labels)) != len(labels):
        raise _fail(entry, "labels", "has duplicate labels")
    return tuple(labels)


def _counts(arrays: Mapping, key: str, shape: tuple) -> np.ndarray:
    a = check_array(arrays, key, dtype="iu", shape=shape, low=0, high=MAX_COUNT)
    return a.astype(np.float64)


def model_from_state(
    cls: type, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> Any:
    """Rebuild a model from :func:`model_to_state` output, checking every field and array.

    Raises
    ------
    ModelFormatError
        Naming the field or array: wrong type or version, unknown or missing keys, parameters
        out of range, duplicate ADLs or labels, counts of the wrong shape or dtype, negative,
        above :data:`MAX_COUNT`, or inconsistent with ``n_sequences`` or the parameters.
    """
    check_type(meta, "IntentModel", (STATE_VERSION,))
    check_keys(meta, ["params", "adls"])
    if not isinstance(arrays, Mapping):
        raise ModelFormatError(f"arrays: expected a mapping, got {type(arrays).__name__}")
    model = cls(**_params(cls, meta))
    entries = check_field(meta, "adls", list)
    if not entries:
        raise _fail(meta, "adls", "must be a non-empty list")
    expected = {f"adl{i}/{name}" for i in range(len(entries)) for name in _ARRAYS}
    extra = sorted(set(arrays) - expected)
    if extra:
        raise ModelFormatError(f"array {getattr(arrays, 'path', '')}{extra[0]!r}: unexpected")
    tables: dict[str, AdlTables] = {}
    n_sequences: dict[str, int] = {}
    base = getattr(meta, "path", "")
    for i, raw in enumerate(entries):
        if not isinstance(raw, dict):
            raise _fail(meta, f"adls/{i}", f"must be a dict, got {type(raw).__name__}")
        entry = StateDict(raw, path=f"{base}adls/{i}/")
        check_keys(entry, _ADL_KEYS)
        name = check_field(entry, "name", str)
        if not name or name in tables:
            raise _fail(entry, "name", f"empty or duplicate ADL {name!r}")
        labels = _labels(entry)
        n_seq = check_field(entry, "n_sequences", int, low=1, high=MAX_COUNT)
        k = len(labels)
        first = _counts(arrays, f"adl{i}/first_counts", (k,))
        trans = _counts(arrays, f"adl{i}/transition_counts", (2, k, k))
        visits = _counts(arrays, f"adl{i}/visit_counts", (k, None, 2))
        where = f"array '{getattr(arrays, 'path', '')}adl{i}/"
        if visits.shape[1] < 1:
            raise ModelFormatError(f"{where}visit_counts': needs at least one visit count")
        if int(first.sum()) != n_seq:
            raise ModelFormatError(
                f"{where}first_counts': sum to {int(first.sum())}, expected n_sequences={n_seq}"
            )
        if not model.use_indicator and trans[1].any():
            raise ModelFormatError(f"{where}transition_counts': indicator-1 counts in a model "
                                   "without use_indicator")
        if not model.duration_aware and visits.any():
            raise ModelFormatError(f"{where}visit_counts': duration counts in a model without "
                                   "duration_aware")
        tab = AdlTables(labels=labels, first_counts=first, trans_counts=trans,
                        visit_counts=visits)
        try:
            model._compile(tab)
        except (np.linalg.LinAlgError, FloatingPointError, OverflowError) as exc:
            problem = f"the counts cannot be compiled ({exc})"
            raise ModelFormatError(f"{where[:-1]}': {problem}") from None
        _check_compiled(tab, f"{where[:-1]}'")
        tables[name] = tab
        n_sequences[name] = n_seq
    model._set_fitted(tables, n_sequences)
    return model


def _check_compiled(tab: AdlTables, where: str) -> None:
    """Refuse counts whose compiled tables are not finite (so that every prediction is)."""
    parts = [tab.initial, tab.prior, tab.indicator_prior, tab.conditional, tab.marginal]
    fitted = tab.hazard_fitted
    parts.append(tab.hazard_table[fitted])
    logistic = fitted & ~np.isnan(tab.hazard_coef[:, 0])
    parts.append(tab.hazard_coef[logistic])
    if not all(np.isfinite(p).all() for p in parts):
        raise ModelFormatError(f"{where}: the counts give non-finite probability tables")
