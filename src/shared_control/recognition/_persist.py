"""Helpers the recognisers share to write and check their ``(meta, arrays)`` states.

Class labels go into the JSON part as a list plus the kind of their dtype, so a model fitted on
integer labels predicts integers again after a round trip and one fitted on strings predicts
strings.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from sklearn.utils.validation import check_is_fitted

from shared_control import hdc
from shared_control.data import LABEL_SEP
from shared_control.errors import ModelFormatError
from shared_control.state import (
    check_array,
    check_field,
    check_keys,
    check_type,
    nest,
    unnest,
)

__all__ = ["check_hv_array", "check_params", "labels_from_meta", "labels_to_meta"]

_KINDS = {"str": str, "int": int, "float": float, "bool": bool}


# The file forms of HDCClassifier and ADLRecognizer: versions and stored parameters.
_HDC_VERSION = 1
#: Constructor parameters stored in a state (``random_state`` only draws the vectors in fit).
_HDC_PARAMS = {"dim": int, "n_levels": (int, type(None)), "ngram": int, "clip_quantile": float,
                "temperature": float, "missing_value": (float, type(None)), "encoder": str,
                "anchor": float}
_ADL_VERSION = 1
#: Constructor parameters stored in a state (``random_state`` only draws the vectors in fit).
_ADL_PARAMS = {"dim": int, "window_frames": int, "step_frames": int,
                "n_levels": (int, type(None)),
                "ngram": int, "clip_quantile": float, "temperature": float, "prototypes": str,
                "indicator": bool, "indicator_frames": int, "indicator_ngram": int,
                "missing_value": (float, type(None)), "encoder": str, "anchor": float,
                "electrode_grid": (list, type(None))}



def labels_to_meta(classes) -> dict[str, Any]:
    """``{"values": [...], "kind": "str" | "int" | "float" | "bool"}`` of a label array.

    Raises
    ------
    ValueError
        For labels that are not all strings, all integers, all finite floats or all booleans.
    """
    arr = np.asarray(classes)
    values = [v.item() if isinstance(v, np.generic) else v for v in arr.tolist()]
    for kind, typ in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if kind == "int":
            ok = all(isinstance(v, int) and not isinstance(v, bool) for v in values)
        elif kind == "float":
            ok = all(isinstance(v, float) and np.isfinite(v) for v in values)
        else:
            ok = all(isinstance(v, typ) for v in values)
        if ok:
            return {"values": values, "kind": kind}
    raise ValueError(f"class labels {values[:5]!r} cannot be saved: use str, int, float or bool "
                     "labels of one kind")


def labels_from_meta(meta: Mapping[str, Any], key: str, *, min_count: int = 1) -> np.ndarray:
    """The label array stored by :func:`labels_to_meta` under ``meta[key]``, checked.

    Raises
    ------
    ModelFormatError
        For a missing field, a bad kind, values of another type, repeats or fewer than
        ``min_count`` labels.
    """
    entry = check_field(meta, key, dict)
    kind = check_field(entry, "kind", str, choices=tuple(_KINDS))
    values = check_field(entry, "values", list)
    typ = _KINDS[kind]
    for v in values:
        bad = not isinstance(v, typ) or (typ is int and isinstance(v, bool))
        if typ is float:
            bad = isinstance(v, bool) or not isinstance(v, float | int) or not np.isfinite(v)
        if bad:
            raise ModelFormatError(f"state field {key!r}: label {v!r} is not of kind {kind!r}")
    if len(values) < min_count:
        raise ModelFormatError(f"state field {key!r}: needs at least {min_count} label(s), "
                               f"got {len(values)}")
    if len(set(values)) != len(values):
        raise ModelFormatError(f"state field {key!r}: repeated labels")
    if kind == "str":
        return np.array(values, dtype=str) if values else np.empty(0, dtype=str)
    return np.array(values, dtype={"int": np.int64, "float": np.float64, "bool": bool}[kind])


def check_hv_array(arrays: Mapping[str, np.ndarray], key: str, dim: int,
                   rows: int | None = None) -> np.ndarray:
    """A bit-packed hypervector array ``(n_words,)`` or ``(rows, n_words)``, padding bits zero."""
    nw = hdc.n_words(dim)
    shape = (nw,) if rows is None else (rows, nw)
    a = check_array(arrays, key, dtype=np.uint64, shape=shape)
    if a.size and np.any(a[..., -1] & ~hdc.tail_mask(dim)):
        raise ModelFormatError(f"array {key!r}: non-zero padding bits beyond dim={dim}")
    return np.ascontiguousarray(a)


def check_params(meta: Mapping[str, Any], make: Callable[..., Any], fields: dict[str, Any]):
    """Build an estimator from ``meta["params"]`` and run its own parameter checks.

    Parameters
    ----------
    meta : mapping
        The state; ``meta["params"]`` is a dict holding exactly the keys of ``fields``.
    make : callable
        The estimator class.
    fields : dict
        Parameter name -> accepted type(s) for :func:`shared_control.state.check_field`.

    Raises
    ------
    ModelFormatError
        Naming the parameter, for a missing, unknown, mistyped or out-of-range value.
    """
    params = check_field(meta, "params", dict)
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise ModelFormatError(f"state field 'params': unknown parameter(s) {unknown}")
    values = {k: check_field(params, k, kind) for k, kind in fields.items()}
    est = make(**values)
    try:
        est._check_params()
    except ValueError as exc:
        raise ModelFormatError(f"state field 'params': {exc}") from None
    return est


def hdc_from_state(cls, meta, arrays, encoder_from=None):
    """The body of :meth:`HDCClassifier.from_state` (see there)."""
    check_type(meta, "HDCClassifier", (_HDC_VERSION,))
    check_keys(meta, ("params", "classes", "n_channels", "encoder", "memory"))
    clf = check_params(meta, cls, _HDC_PARAMS)
    dim, n_levels = int(clf.dim), clf.n_levels_
    classes = labels_from_meta(meta, "classes")
    n_ch = check_field(meta, "n_channels", int, low=1)
    kind = check_field(meta, "encoder", str, choices=("own", "shared"))
    if kind == "shared":
        if encoder_from is None:
            raise ModelFormatError("state field 'encoder': this classifier shares another "
                                   "one's encoder; pass encoder_from")
        check_is_fitted(encoder_from, "channel_vectors_")
        for k in ("dim", "n_levels", "clip_quantile", "missing_value", "encoder", "anchor"):
            if getattr(encoder_from, k) != getattr(clf, k):
                raise ModelFormatError(f"state field 'params': {k}={getattr(clf, k)!r} "
                                       "differs from the shared encoder's "
                                       f"{getattr(encoder_from, k)!r}")
        if int(encoder_from.n_channels_) != n_ch:
            raise ModelFormatError(f"state field 'n_channels': {n_ch}, the shared encoder "
                                   f"has {encoder_from.n_channels_}")
        clf._adopt_encoder(encoder_from)
    else:
        if encoder_from is not None:
            raise ModelFormatError("state field 'encoder': the state has its own encoder")
        low = check_array(arrays, "channel_low", dtype=np.float64, shape=(n_ch,),
                          finite=True)
        high = check_array(arrays, "channel_high", dtype=np.float64, shape=(n_ch,),
                           finite=True)
        if np.any(high < low):
            raise ModelFormatError("array 'channel_high': below channel_low")
        clf.channel_low_ = np.ascontiguousarray(low, dtype=np.float64).copy()
        clf.channel_high_ = np.ascontiguousarray(high, dtype=np.float64).copy()
        span = clf.channel_high_ - clf.channel_low_
        clf._inv_span = np.where(span > 0, 1.0 / np.where(span > 0, span, 1.0), 0.0)
        if not np.isfinite(clf._inv_span).all():
            raise ModelFormatError("array 'channel_high': value range too small")
        clf.channel_vectors_ = check_hv_array(arrays, "channel_vectors", dim, n_ch).copy()
        rows = n_levels if clf.encoder == "level" else 0
        clf.level_vectors_ = check_hv_array(arrays, "level_vectors", dim, rows).copy()
        clf._spatial_tie = check_hv_array(arrays, "spatial_tie", dim).copy()
        clf._window_tie = check_hv_array(arrays, "window_tie", dim).copy()
        clf.anchor_vector_ = check_hv_array(arrays, "anchor_vector", dim).copy()
        aw = check_array(arrays, "anchor_weight", dtype=np.int64, shape=(), low=0,
                         high=0 if clf.encoder == "level" else 1 << 40)
        clf.anchor_weight_ = int(aw)
        clf._table = None
        clf._ensure_table()
        clf.n_channels_ = clf.n_features_in_ = n_ch
    if classes.size > 1 and not np.all(classes[:-1] < classes[1:]):
        raise ModelFormatError("state field 'classes': labels must be sorted")
    k = len(classes)
    n_ex = check_array(arrays, "n_examples", dtype=np.int64, shape=(k,), low=0)
    memory = hdc.AssociativeMemory.from_state(*unnest("memory", meta, arrays))
    if memory.dim != dim:
        raise ModelFormatError(f"state field 'memory/dim': {memory.dim}, expected {dim}")
    keys = list(memory.classes)
    if not keys or any(not isinstance(c, int) or not 0 <= c < k for c in keys):
        raise ModelFormatError(f"state field 'memory/classes': expected class indices in "
                               f"[0, {k}), at least one, got {keys}")
    if not np.array_equal(memory.n_examples, n_ex[keys]) or np.any(
            np.delete(n_ex, keys) != 0):
        raise ModelFormatError("array 'n_examples': does not match the memory's counts")
    clf.classes_ = classes
    clf.memory_ = memory
    clf.n_examples_ = n_ex.astype(np.int64).copy()
    return clf


def adl_from_state(cls, meta, arrays, classifier_cls):
    """The body of :meth:`ADLRecognizer.from_state` (see there); ``classifier_cls`` reads its
    HDC classifiers."""
    check_type(meta, "ADLRecognizer", (_ADL_VERSION,))
    adls = check_field(meta, "indicator_adls", list)
    check_keys(meta, ("params", "n_channels", "recurrent", "indicator_adls", "classifier"),
               [f"indicator{i}" for i in range(len(adls))])
    rec = check_params(meta, cls, _ADL_PARAMS)
    clf = classifier_cls.from_state(*unnest("classifier", meta, arrays))
    for k, v in (("dim", rec.dim), ("n_levels", rec.n_levels), ("ngram", rec.ngram),
                 ("clip_quantile", rec.clip_quantile), ("temperature", rec.temperature),
                 ("missing_value", rec.missing_value), ("encoder", rec.encoder),
                 ("anchor", rec.anchor)):
        if getattr(clf, k) != v:
            raise ModelFormatError(f"state field 'classifier/params': {k}="
                                   f"{getattr(clf, k)!r} differs from the recogniser's {v!r}")
    n_ch = check_field(meta, "n_channels", int, low=1)
    if n_ch != clf.n_channels_:
        raise ModelFormatError(f"state field 'n_channels': {n_ch}, the classifier has "
                               f"{clf.n_channels_}")
    if clf.classes_.dtype.kind != "U":
        raise ModelFormatError("state field 'classifier/classes': ADL prototypes are named "
                               "by strings")
    names = [str(c) for c in clf.classes_]
    if rec.prototypes == "subtask" and any(LABEL_SEP not in c for c in names):
        raise ModelFormatError(f"state field 'classifier/classes': prototypes must be "
                               f"named 'adl{LABEL_SEP}subtask'")
    rec.classifier_ = clf
    rec._set_prototypes(clf.classes_)
    known = set(rec.classes_.tolist())
    recurrent = check_field(meta, "recurrent", dict)
    rec.recurrent_ = {}
    for a, subs in recurrent.items():
        subs = check_field(recurrent, a, list)
        if a not in known or any(not isinstance(x, str) for x in subs):
            raise ModelFormatError(f"state field 'recurrent': ADL {a!r} unknown or its "
                                   "sub-tasks are not strings")
        rec.recurrent_[a] = tuple(subs)
    rec.indicators_ = {}
    if len(set(adls)) != len(adls):
        raise ModelFormatError("state field 'indicator_adls': repeated ADLs")
    for i, a in enumerate(adls):
        if not isinstance(a, str) or a not in known:
            raise ModelFormatError(f"state field 'indicator_adls': unknown ADL {a!r}")
        ind = classifier_cls.from_state(*unnest(f"indicator{i}", meta, arrays),
                                       encoder_from=clf)
        if ind.ngram != rec.indicator_ngram or ind.temperature != rec.temperature:
            raise ModelFormatError(f"state field 'indicator{i}/params': ngram or "
                                   "temperature differs from the recogniser's")
        for c in ind.classes_:
            parts = str(c).rsplit(LABEL_SEP, 1)
            if ind.classes_.dtype.kind != "U" or len(parts) != 2 or parts[1] not in ("0", "1"):
                raise ModelFormatError(f"state field 'indicator{i}/classes': expected "
                                       f"'subtask{LABEL_SEP}0' / 'subtask{LABEL_SEP}1', got {c!r}")
        rec.indicators_[a] = ind
    rec.n_channels_ = n_ch
    return rec


def hdc_to_state(clf, include_encoder: bool) -> tuple[dict, dict[str, np.ndarray]]:
    """The body of :meth:`HDCClassifier.to_state` (see there)."""
    check_is_fitted(clf, "memory_")
    meta: dict = {"type": "HDCClassifier", "version": _HDC_VERSION,
                  "params": {k: getattr(clf, k) for k in _HDC_PARAMS},
                  "classes": labels_to_meta(clf.classes_),
                  "n_channels": int(clf.n_channels_),
                  "encoder": "own" if include_encoder else "shared"}
    arrays = {"n_examples": np.asarray(clf.n_examples_, dtype=np.int64).copy()}
    if include_encoder:
        arrays.update(channel_low=clf.channel_low_.copy(),
                      channel_high=clf.channel_high_.copy(),
                      channel_vectors=clf.channel_vectors_.copy(),
                      level_vectors=clf.level_vectors_.copy(),
                      spatial_tie=clf._spatial_tie.copy(),
                      window_tie=clf._window_tie.copy(),
                      anchor_vector=clf.anchor_vector_.copy(),
                      anchor_weight=np.array(clf.anchor_weight_, dtype=np.int64))
    m, a = nest("memory", *clf.memory_.to_state())
    meta.update(m)
    arrays.update(a)
    return meta, arrays


def adl_to_state(rec) -> tuple[dict, dict[str, np.ndarray]]:
    """The body of :meth:`ADLRecognizer.to_state` (see there)."""
    check_is_fitted(rec, "classifier_")
    meta: dict = {"type": "ADLRecognizer", "version": _ADL_VERSION,
                  "params": {k: (np.asarray(v).tolist() if k == "electrode_grid"
                                 and v is not None else v)
                             for k in _ADL_PARAMS for v in [getattr(rec, k)]},
                  "n_channels": int(rec.n_channels_),
                  "recurrent": {a: list(v) for a, v in rec.recurrent_.items()},
                  "indicator_adls": list(rec.indicators_)}
    m, arrays = nest("classifier", *rec.classifier_.to_state())
    meta.update(m)
    for i, ind in enumerate(rec.indicators_.values()):
        m, a = nest(f"indicator{i}", *ind.to_state(include_encoder=False))
        meta.update(m)
        arrays.update(a)
    return meta, arrays
