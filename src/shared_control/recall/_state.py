"""The saved state of :class:`~shared_control.recall.ReactiveRecall` (``to_state``/``from_state``).

``meta``: ``type``, ``version``, ``variant``, ``dim``, ``random_state`` (an int or None), the
names (``adls``, ``force_states``, ``actuations``, ``safe_actuation``, ``pv_names``), ``n_items``,
``subtasks`` (one ``{"adl", "name", "force_independent", "actuation": [4 names]}`` each) and
``checksum`` (BLAKE2b of the vectors, so a modified vector is caught even outside a checksummed
container). ``arrays``: the bit-packed ``uint64`` program vectors ``pvs`` and the item memories
``adl_vectors``, ``subtask_vectors``, ``force_vectors``, ``actuation_vectors``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from shared_control.data import FORCE_STATES
from shared_control.errors import ModelFormatError
from shared_control.hdc import n_words, tail_mask
from shared_control.state import check_array, check_field, check_keys, check_type

__all__ = ["ARRAY_KEYS", "STATE_VERSION", "VARIANTS", "recall_from_state", "recall_to_state"]

#: The program-vector layouts ``ReactiveRecall`` implements: the paper's three (Fig. 5) and
#: two of the project's.
VARIANTS: tuple[str, ...] = ("naive", "pruned", "two_pv", "per_adl", "corrected")
STATE_VERSION = 1
ARRAY_KEYS = ("pvs", "adl_vectors", "subtask_vectors", "force_vectors", "actuation_vectors")
_FIELDS = ("variant", "dim", "random_state", "adls", "force_states", "actuations",
           "safe_actuation", "subtasks", "pv_names", "n_items", "checksum")
_SUBTASK_KEYS = {"adl", "name", "force_independent", "actuation"}


def checksum(arrays: Mapping[str, np.ndarray]) -> str:
    """BLAKE2b-128 of the five vector arrays (shape and little-endian words), hex."""
    h = hashlib.blake2b(digest_size=16)
    for k in ARRAY_KEYS:
        a = np.ascontiguousarray(arrays[k], dtype="<u8")
        h.update(k.encode())
        h.update(np.asarray(a.shape, dtype="<i8").tobytes())
        h.update(a.tobytes())
    return h.hexdigest()


def recall_to_state(rr: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(meta, arrays)`` of a fitted model (see the module docstring)."""
    arrays = {k: np.array(getattr(rr, f"{k}_"), dtype=np.uint64, copy=True) for k in ARRAY_KEYS}
    seed = rr.random_state
    meta = {
        "type": "ReactiveRecall",
        "version": STATE_VERSION,
        "variant": rr._variant,
        "dim": int(rr.dim_),
        "random_state": int(seed) if isinstance(seed, int | np.integer) else None,
        "adls": list(rr.adls_),
        "force_states": list(FORCE_STATES),
        "actuations": list(rr.actuations_),
        "safe_actuation": rr.safe_actuation_,
        "subtasks": [
            {"adl": a, "name": s, "force_independent": bool(rr.force_independent_[i]),
             "actuation": [rr.actuations_[k] for k in rr.table_[i]]}
            for i, (a, s) in enumerate(rr.subtasks_)
        ],
        "pv_names": list(rr.pv_names_),
        "n_items": [int(n) for n in rr.n_items_],
        "checksum": checksum(arrays),
    }
    return meta, arrays


def _fail(meta: Any, key: str, problem: str) -> ModelFormatError:
    return ModelFormatError(f"state field '{getattr(meta, 'path', '')}{key}': {problem}")


def _names(meta: Mapping, key: str) -> list[str]:
    names = check_field(meta, key, list)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise _fail(meta, key, "must be a non-empty list of non-empty strings")
    if len(set(names)) != len(names):
        raise _fail(meta, key, f"repeats names: {sorted({n for n in names if names.count(n) > 1})}")
    return names


def _subtasks(meta: Mapping, adls: list[str], actuations: list[str]) -> list[dict[str, Any]]:
    subtasks = check_field(meta, "subtasks", list)
    if not subtasks:
        raise _fail(meta, "subtasks", "lists no sub-tasks")
    seen = set()
    for i, s in enumerate(subtasks):
        key = f"subtasks/{i}"
        if not isinstance(s, dict) or set(s) != _SUBTASK_KEYS:
            raise _fail(meta, key, "must have exactly adl, name, force_independent, actuation")
        if s["adl"] not in adls:
            raise _fail(meta, key, f"unknown ADL {s['adl']!r}")
        if not isinstance(s["name"], str) or not s["name"]:
            raise _fail(meta, key, "name must be a non-empty string")
        if (s["adl"], s["name"]) in seen:
            raise _fail(meta, key, f"repeated sub-task {s['adl']}/{s['name']}")
        seen.add((s["adl"], s["name"]))
        if not isinstance(s["force_independent"], bool):
            raise _fail(meta, key, "force_independent must be true or false")
        acts = s["actuation"]
        if not isinstance(acts, list) or len(acts) != len(FORCE_STATES):
            raise _fail(meta, key, f"actuation must list {len(FORCE_STATES)} names")
        for a in acts:
            if not isinstance(a, str) or a not in actuations:
                raise _fail(meta, key, f"unknown actuation {a!r}")
        if s["force_independent"] and len(set(acts)) != 1:
            raise _fail(meta, key, f"force-independent sub-task with varying actuations {acts}")
    return subtasks


def recall_from_state(
    cls: type, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> Any:
    """Rebuild a fitted model from :func:`recall_to_state` output, checking everything.

    Raises
    ------
    ModelFormatError
        Naming the field or array: missing or unknown keys, wrong types, unknown or repeated
        names, an inconsistent table, vectors of the wrong dtype or shape, non-zero padding bits,
        a checksum mismatch, PV names or item counts that do not match the variant and table.
    """
    check_type(meta, "ReactiveRecall", (STATE_VERSION,))
    check_keys(meta, _FIELDS)
    variant = check_field(meta, "variant", str, choices=VARIANTS)
    dim = check_field(meta, "dim", int, low=64)
    seed = check_field(meta, "random_state", (int, type(None)))
    if check_field(meta, "force_states", list) != list(FORCE_STATES):
        raise _fail(meta, "force_states", f"{meta['force_states']} differ from {FORCE_STATES}")
    adls, actuations = _names(meta, "adls"), _names(meta, "actuations")
    pv_names = _names(meta, "pv_names")
    if check_field(meta, "safe_actuation", str) not in actuations:
        raise _fail(meta, "safe_actuation", f"{meta['safe_actuation']!r} is not an actuation")
    n_items = check_field(meta, "n_items", list)
    if not all(isinstance(n, int) and not isinstance(n, bool) for n in n_items):
        raise _fail(meta, "n_items", "must be a list of integers")
    subtasks = _subtasks(meta, adls, actuations)
    if not isinstance(arrays, Mapping):
        raise ModelFormatError(f"arrays: expected a mapping, got {type(arrays).__name__}")
    extra = sorted(set(arrays) - set(ARRAY_KEYS))
    if extra:
        raise ModelFormatError(f"array {getattr(arrays, 'path', '')}{extra[0]!r}: unexpected")
    nw = n_words(dim)
    rows = {"pvs": len(pv_names), "adl_vectors": len(adls), "subtask_vectors": len(subtasks),
            "force_vectors": len(FORCE_STATES), "actuation_vectors": len(actuations)}
    vecs = {}
    for k in ARRAY_KEYS:
        a = check_array(arrays, k, dtype=np.uint64, shape=(rows[k], nw))
        if a.size and np.any(a[:, -1] & ~tail_mask(dim)):
            raise ModelFormatError(f"array '{getattr(arrays, 'path', '')}{k}': non-zero padding "
                                   f"bits beyond dim={dim}")
        vecs[k] = np.ascontiguousarray(a).copy()
    if checksum(vecs) != check_field(meta, "checksum", str):
        raise _fail(meta, "checksum", "mismatch: the vectors were modified or corrupted")
    self = cls(variant=variant, dim=dim, random_state=seed)
    act_index = {a: k for k, a in enumerate(actuations)}
    self.dim_ = dim
    self.adls_ = tuple(adls)
    self.subtasks_ = tuple((s["adl"], s["name"]) for s in subtasks)
    self.force_states_ = FORCE_STATES
    self.actuations_ = tuple(actuations)
    self.classes_ = np.array(self.actuations_)
    self.safe_actuation_ = meta["safe_actuation"]
    self.force_independent_ = np.array([s["force_independent"] for s in subtasks], dtype=bool)
    self.table_ = np.array([[act_index[a] for a in s["actuation"]] for s in subtasks],
                           dtype=np.intp).reshape(len(subtasks), len(FORCE_STATES))
    for k in ARRAY_KEYS:
        setattr(self, f"{k}_", vecs[k])
    self._variant = variant
    self._build_tables()
    if tuple(pv_names) != self.pv_names_:
        raise _fail(meta, "pv_names", f"{pv_names} do not match variant {variant!r} "
                    f"(expected {list(self.pv_names_)})")
    if tuple(n_items) != self.n_items_:
        raise _fail(meta, "n_items", f"{n_items} do not match the stored table "
                    f"(expected {list(self.n_items_)})")
    return self
