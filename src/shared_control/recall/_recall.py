"""ReactiveRecall: a profile's (ADL, sub-task, force state) -> actuation map in HDC PVs."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from shared_control._numbers import check_number
from shared_control._rng import as_generator
from shared_control.data import FORCE_STATES
from shared_control.errors import UnknownLabelError
from shared_control.hdc import ItemMemory, bundle, n_words, pack, tail_mask, unpack
from shared_control.recall import _kernels
from shared_control.recall._state import VARIANTS, recall_from_state, recall_to_state
from shared_control.state import load_state, save_state

__all__ = ["VARIANTS", "ReactiveRecall"]

_KIND = "ReactiveRecall"  # the kind of model folder ReactiveRecall.save writes
_NO_FORCE = len(FORCE_STATES)  # row of the force table that is all zeros: "no force bound"
# The corrected variant repeats its correction pass at most this many times (it stops earlier
# as soon as every stored item recalls correctly with the required margin).
_MAX_CORRECTION_PASSES = 64


def _check_dim(dim) -> int:
    return check_number(dim, "dim", low=64, integer=True)


def _check_variant(variant) -> str:
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    return variant


class ReactiveRecall(BaseEstimator):
    """HDC recall of reactive behaviour: program vectors (PVs) holding a profile's actuation map.

    Every (ADL, sub-task, force state) combination of the profile is stored as the binding
    ``ADL ^ S ^ F ^ Act`` of random hypervectors (XOR), and the bindings are bundled (bitwise
    majority) into program vectors, as in the paper's Eq. 1 and Fig. 2. Recall unbinds the query's
    ADL, sub-task and force vectors from the PV and cleans the noisy result up against the item
    memory of actuations.

    Parameters
    ----------
    variant : {"naive", "pruned", "two_pv", "per_adl", "corrected"}, default "two_pv"
        How the items are laid out in PVs:

        - ``"naive"``: every ``ADL ^ S ^ F ^ Act`` in one PV (300 items for ``paper.toml``).
        - ``"pruned"``: force-independent sub-tasks stored once, with the no-contact force vector,
          and always queried with no contact (234 items).
        - ``"two_pv"`` (the paper's adopted model): force-dependent items ``ADL ^ S ^ F ^ Act`` in
          PV1 (212) and force-independent ones ``ADL ^ S ^ Act`` in PV2 (22); the profile's
          force-dependency flag picks the PV.
        - ``"per_adl"`` (beyond the paper): one PV per ADL, each holding that ADL's items in the
          two_pv form (force vector bound only for force-dependent sub-tasks); about 50 items per
          PV for ``paper.toml``.
        - ``"corrected"`` (beyond the paper): the per_adl layout, then correction passes on the
          integer bit counts of each PV: every stored item that recalls wrongly, or with a margin
          under one standard deviation of random-vector noise, adds its binding once more and
          subtracts the binding it was confused with, and the counts are re-thresholded (at most
          64 passes; the best pass is kept). The stored PVs stay binary, so footprint and
          recall time equal per_adl's.
    dim : int, default 10_000
        Hypervector dimension D in bits (>= 64).
    random_state : None, int, Generator or RandomState
        Seeds the item memories (ADLs, sub-tasks, force states, actuations) and majority
        tie-breaks.

    Attributes
    ----------
    dim_ : int
    adls_ : tuple of str
    subtasks_ : tuple of (str, str)
        ``(adl, subtask)`` pairs in profile order; row ``i`` of ``subtask_vectors_``.
    force_states_ : tuple of str
        ``FORCE_STATES``.
    actuations_, classes_ : tuple of str, ndarray of str
        The actuation vocabulary in profile order (cleanup candidates).
    safe_actuation_ : str
    force_independent_ : ndarray of bool, shape (n_subtasks,)
    table_ : ndarray of int, shape (n_subtasks, 4)
        Index into ``actuations_`` of the stored actuation of each sub-task and force state.
    pv_names_ : tuple of str
    n_items_ : tuple of int
        Number of items bundled into each PV (``(300,)``, ``(234,)``, ``(212, 22)`` for
        naive, pruned and two_pv on ``paper.toml``).
    pvs_ : ndarray of uint64, shape (n_pvs, n_words)
    adl_vectors_, subtask_vectors_, force_vectors_, actuation_vectors_ : ndarray of uint64
        The item memories, one bit-packed row per name.
    """

    def __init__(self, variant: str = "two_pv", dim: int = 10_000, random_state=None) -> None:
        self.variant = variant
        self.dim = dim
        self.random_state = random_state

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, profile, y=None) -> ReactiveRecall:
        """Store the profile's actuation map in program vectors.

        Parameters
        ----------
        profile : shared_control.data.Profile
            Anything with ``adls``, ``subtasks(adl)``, ``is_force_independent(adl, subtask)``,
            ``actuation(adl, subtask, force_state)``, ``actuations`` and ``safe_actuation``.
        y : ignored

        Returns
        -------
        self
        """
        variant = _check_variant(self.variant)
        dim = _check_dim(self.dim)
        adls, subtasks, fi, table, actuations, safe = _read_profile(profile)
        gen = as_generator(self.random_state)
        mems = [
            ItemMemory(adls, dim, gen),
            ItemMemory([f"{a}/{s}" for a, s in subtasks], dim, gen),
            ItemMemory(FORCE_STATES, dim, gen),
            ItemMemory(actuations, dim, gen),
        ]
        self.dim_ = dim
        self.adls_ = adls
        self.subtasks_ = subtasks
        self.force_states_ = FORCE_STATES
        self.actuations_ = actuations
        self.classes_ = np.array(actuations)
        self.safe_actuation_ = safe
        self.force_independent_ = fi
        self.table_ = table
        self.adl_vectors_, self.subtask_vectors_, self.force_vectors_, self.actuation_vectors_ = (
            m.vectors for m in mems
        )
        self._variant = variant
        layout = self._build_tables()
        self.pvs_ = self._bundle(layout, gen)
        if variant == "corrected":
            self._correct(layout, gen)
        return self

    def _build_tables(self) -> dict[str, Any]:
        """Derive the query routing and item lists from the table and the variant."""
        variant = self._variant
        n_sub = len(self.subtasks_)
        adl_index = {a: k for k, a in enumerate(self.adls_)}
        sub_adl = np.array([adl_index[a] for a, _ in self.subtasks_], dtype=np.intp)
        if variant in ("naive", "pruned"):
            pv_names: tuple[str, ...] = ("pv",)
        elif variant == "two_pv":
            pv_names = ("pv1", "pv2")
        else:
            pv_names = self.adls_
        # route[i, j] = (pv, force row) of the query (sub-task i, force state j)
        route_pv = np.empty((n_sub, len(FORCE_STATES)), dtype=np.intp)
        route_f = np.empty_like(route_pv)
        for i in range(n_sub):
            for j in range(len(FORCE_STATES)):
                if variant == "naive" or not self.force_independent_[i]:
                    f = j
                else:
                    f = 0 if variant == "pruned" else _NO_FORCE
                if variant in ("naive", "pruned"):
                    p = 0
                elif variant == "two_pv":
                    p = 1 if self.force_independent_[i] else 0
                else:
                    p = sub_adl[i]
                route_pv[i, j], route_f[i, j] = p, f
        # stored items: the distinct (pv, sub-task, force row) routes, in profile order
        items: list[tuple[int, int, int]] = []
        seen: set[tuple[int, int, int]] = set()
        for i in range(n_sub):
            for j in range(len(FORCE_STATES)):
                key = (int(route_pv[i, j]), i, int(route_f[i, j]))
                if key not in seen:
                    seen.add(key)
                    items.append(key)
        item_pv = np.array([k[0] for k in items], dtype=np.intp)
        item_sub = np.array([k[1] for k in items], dtype=np.intp)
        item_f = np.array([k[2] for k in items], dtype=np.intp)
        # every route of one item names the same actuation (force-independent rows are constant)
        item_act = np.array([self.table_[i, 0 if f == _NO_FORCE else f] for _, i, f in items],
                            dtype=np.intp)
        n_items = tuple(int(np.sum(item_pv == p)) for p in range(len(pv_names)))

        nw = n_words(self.dim_)
        self._keys = np.ascontiguousarray(
            self.adl_vectors_[sub_adl] ^ self.subtask_vectors_)  # ADL ^ S, one row per sub-task
        self._forces = np.zeros((len(FORCE_STATES) + 1, nw), dtype=np.uint64)
        self._forces[: len(FORCE_STATES)] = self.force_vectors_
        self.pv_names_ = pv_names
        self.n_items_ = n_items
        # the hot path: one dict lookup per query
        lookup: dict[tuple, tuple[int, int, int]] = {}
        for i, (a, s) in enumerate(self.subtasks_):
            for j, fs in enumerate(FORCE_STATES):
                lookup[(a, s, fs)] = (int(route_pv[i, j]), i, int(route_f[i, j]))
            if self.force_independent_[i]:
                lookup[(a, s, None)] = lookup[(a, s, FORCE_STATES[0])]
        self._lookup = lookup
        self._sub_index = {pair: i for i, pair in enumerate(self.subtasks_)}
        # every query the profile defines, for recall_accuracy()
        self._q_pv = np.ascontiguousarray(route_pv.ravel())
        self._q_sub = np.repeat(np.arange(n_sub, dtype=np.intp), len(FORCE_STATES))
        self._q_f = np.ascontiguousarray(route_f.ravel())
        self._q_truth = self.table_.ravel().astype(np.intp)
        return {"pv": item_pv, "sub": item_sub, "f": item_f, "act": item_act}

    def _item_vectors(self, layout, mask) -> np.ndarray:
        return (self._keys[layout["sub"][mask]] ^ self._forces[layout["f"][mask]]
                ^ self.actuation_vectors_[layout["act"][mask]])

    def _bundle(self, layout, gen) -> np.ndarray:
        pvs = np.zeros((len(self.pv_names_), n_words(self.dim_)), dtype=np.uint64)
        for p in range(len(self.pv_names_)):
            mask = layout["pv"] == p
            if mask.any():  # an empty PV (no force-independent sub-task) is never queried
                pvs[p] = bundle(self._item_vectors(layout, mask), gen)
        return pvs

    def _correct(self, layout, gen) -> None:
        """Correction passes on integer bit counts (the ``corrected`` variant).

        Perceptron-style: each pass recalls every stored item of a PV; every item whose margin
        over its nearest rival is under one standard deviation of random-vector noise
        (``sqrt(D / 2)`` bits) adds its binding ``key ^ Act_true`` to the counts once more and
        subtracts ``key ^ Act_rival``. The pass with the most correct items (then the largest
        worst-case margin) is kept, so correcting never makes the PV worse than plain bundling.
        """
        dim = self.dim_
        need = np.sqrt(dim / 2.0)
        tie_words = as_generator(gen).integers(0, np.iinfo(np.uint64).max, size=(1, n_words(dim)),
                                               dtype=np.uint64, endpoint=True)
        tie_words[:, -1] &= tail_mask(dim)
        tie = unpack(tie_words, dim)[0].astype(bool)
        act_bits = unpack(self.actuation_vectors_, dim).astype(np.int32)
        for p in range(len(self.pv_names_)):
            mask = layout["pv"] == p
            n = int(mask.sum())
            if n == 0:
                continue
            truth = layout["act"][mask]
            items = self._item_vectors(layout, mask)
            keys = items ^ self.actuation_vectors_[truth]  # ADL ^ S (^ F) of each item
            key_bits = unpack(keys, dim).astype(np.int32)
            score = 2 * unpack(items, dim).sum(axis=0, dtype=np.int32) - n  # > 0 means bit 1
            rows = np.arange(n)
            best_pv, best_rank = None, None
            for _ in range(_MAX_CORRECTION_PASSES):
                pv = pack((score > 0) | ((score == 0) & tie))
                dist = np.bitwise_count(pv[None, None, :] ^ keys[:, None, :]
                                        ^ self.actuation_vectors_[None, :, :]).sum(
                                            axis=-1, dtype=np.int64)
                d_true = dist[rows, truth]
                dist[rows, truth] = np.iinfo(np.int64).max
                rival = dist.argmin(axis=1)
                margin = dist[rows, rival] - d_true  # > 0: recalled correctly (no tie)
                rank = (int(np.sum(margin > 0)), int(margin.min()))
                if best_rank is None or rank > best_rank:
                    best_pv, best_rank = pv, rank
                weak = margin < need
                if not weak.any():
                    break
                good = key_bits[weak] ^ act_bits[truth[weak]]
                bad = key_bits[weak] ^ act_bits[rival[weak]]
                score += 2 * (good.sum(axis=0) - bad.sum(axis=0)).astype(np.int32)
            self.pvs_[p] = best_pv

    # -- recall --------------------------------------------------------------------------------
    def recall(self, adl: str, subtask: str, force_state: str | None = None) -> tuple[str, float]:
        """The stored actuation for one query, and the cleanup's confidence.

        Parameters
        ----------
        adl, subtask : str
            The ADL and its sub-task.
        force_state : str or None
            One of ``FORCE_STATES``. Ignored for force-independent sub-tasks in the pruned,
            two_pv, per_adl and corrected variants (queried with no contact or no force), where
            ``None`` is also accepted; required for force-dependent sub-tasks.

        Returns
        -------
        actuation : str
        confidence : float
            The similarity margin, best minus second-best normalised Hamming similarity against
            the actuation item memory, in [0, 1] (about ``2 * (p - 1/2)`` for a correct recall,
            near 0 when two candidates are equally likely).

        Raises
        ------
        UnknownLabelError
            Naming the ADL, sub-task or force state that the profile does not define.
        """
        try:
            p, i, f = self._lookup[(adl, subtask, force_state)]
        except (KeyError, TypeError, AttributeError):
            self._raise_bad_query(adl, subtask, force_state)
        best, d1, d2 = _kernels.recall_one(self.pvs_, p, self._keys, i, self._forces, f,
                                           self.actuation_vectors_)
        return self.actuations_[best], (min(d2, self.dim_) - d1) / self.dim_

    def _raise_bad_query(self, adl, subtask, force_state):
        if not hasattr(self, "_lookup"):
            raise NotFittedError("this ReactiveRecall is not fitted yet; call fit(profile)")
        try:
            known_adl = adl in self.adls_
        except TypeError:
            known_adl = False
        if not known_adl:
            raise UnknownLabelError(f"unknown ADL {adl!r}; known: {', '.join(self.adls_)}")
        try:
            known_sub = (adl, subtask) in self._sub_index
        except TypeError:
            known_sub = False
        if not known_sub:
            names = [s for a, s in self.subtasks_ if a == adl]
            raise UnknownLabelError(
                f"unknown sub-task {subtask!r} of ADL {adl!r}; known: {', '.join(names)}")
        if force_state is None:
            raise UnknownLabelError(
                f"force state None: sub-task {subtask!r} of ADL {adl!r} is force-dependent and "
                f"needs one of {', '.join(FORCE_STATES)}")
        raise UnknownLabelError(
            f"unknown force state {force_state!r}; known: {', '.join(FORCE_STATES)}")

    def _route_batch(self, adls, subtasks, force_states):
        if subtasks is None:
            queries = list(adls)
            bad = [q for q in queries if not isinstance(q, tuple | list) or len(q) != 3]
            if bad:
                raise ValueError(
                    f"queries must be (adl, subtask, force_state) triples, got {bad[0]!r}")
        else:
            adls = list(adls)
            subtasks = list(subtasks)
            if force_states is None or isinstance(force_states, str):
                force_states = [force_states] * len(adls)
            force_states = list(force_states)
            if not len(adls) == len(subtasks) == len(force_states):
                raise ValueError(
                    f"adls, subtasks and force_states differ in length: {len(adls)}, "
                    f"{len(subtasks)}, {len(force_states)}")
            queries = list(zip(adls, subtasks, force_states, strict=True))
        m = len(queries)
        routes = np.empty((3, m), dtype=np.intp)
        lookup = self._lookup if hasattr(self, "_lookup") else {}
        for k, q in enumerate(queries):
            try:
                routes[:, k] = lookup[tuple(q)]
            except (KeyError, TypeError):
                self._raise_bad_query(*q)
        return routes

    def recall_batch(self, adls, subtasks=None, force_states=None) -> tuple[np.ndarray, np.ndarray]:
        """Recall many queries at once.

        Parameters
        ----------
        adls : sequence of str, or sequence of (adl, subtask, force_state) triples
            The ADLs, or (when ``subtasks`` is None) the whole queries.
        subtasks : sequence of str, optional
        force_states : sequence of (str or None), str or None, optional
            One per query, or one for all.

        Returns
        -------
        actuations : ndarray of str, shape (m,)
        confidences : ndarray of float64, shape (m,)
            Similarity margins as in :meth:`recall`.
        """
        routes = self._route_batch(adls, subtasks, force_states)
        best, d1, d2 = self._run(*routes)
        return self.classes_[best], (np.minimum(d2, self.dim_) - d1) / self.dim_

    def _run(self, pv_idx, key_idx, force_idx):
        m = pv_idx.shape[0]
        best = np.empty(m, dtype=np.intp)
        d1 = np.empty(m, dtype=np.int64)
        d2 = np.empty(m, dtype=np.int64)
        _kernels.recall_many(self.pvs_, np.ascontiguousarray(pv_idx), self._keys,
                             np.ascontiguousarray(key_idx), self._forces,
                             np.ascontiguousarray(force_idx), self.actuation_vectors_,
                             best, d1, d2)
        return best, d1, d2

    def recall_accuracy(self, per_pv: bool = False) -> float | dict[str, float]:
        """Fraction of the profile's queries recalled correctly.

        Every (ADL, sub-task, force state) combination is queried (300 for ``paper.toml``);
        force-independent sub-tasks are queried as the variant stores them (no contact or no
        force), so each counts four times, once per force state.

        Parameters
        ----------
        per_pv : bool
            Return ``{pv_name: accuracy}`` over the queries each PV answers instead of the
            overall fraction.
        """
        if not hasattr(self, "_lookup"):
            raise NotFittedError("this ReactiveRecall is not fitted yet; call fit(profile)")
        best, _, _ = self._run(self._q_pv, self._q_sub, self._q_f)
        ok = best == self._q_truth
        if not per_pv:
            return float(ok.mean())
        return {name: float(ok[self._q_pv == p].mean()) if np.any(self._q_pv == p) else 1.0
                for p, name in enumerate(self.pv_names_)}

    def query_distances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hamming distances of every profile query's unbound PV to every actuation.

        Returns
        -------
        distances : ndarray of int64, shape (n_queries, n_actuations), bits
        truth : ndarray of int, shape (n_queries,)
            Index of the stored actuation of each query.
        pv : ndarray of int, shape (n_queries,)
            The PV that answers each query.
        """
        if not hasattr(self, "_lookup"):
            raise NotFittedError("this ReactiveRecall is not fitted yet; call fit(profile)")
        out = np.empty((self._q_pv.shape[0], len(self.actuations_)), dtype=np.int64)
        _kernels.distances_many(self.pvs_, self._q_pv, self._keys, self._q_sub, self._forces,
                                self._q_f, self.actuation_vectors_, out)
        return out, self._q_truth.copy(), self._q_pv.copy()

    @property
    def n_bits_(self) -> int:
        """Bits of the stored program vectors (the model's footprint beyond the item memories)."""
        return int(self.pvs_.shape[0] * self.dim_)

    # -- persistence ---------------------------------------------------------------------------
    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The fitted model as JSON-able ``meta`` and ``uint64`` vector ``arrays`` (no pickle).

        Returns
        -------
        meta : dict
            ``type``, ``version``, the variant, ``dim``, the names, the actuation table,
            ``n_items`` and a checksum of the vectors (layout in ``shared_control.recall._state``).
        arrays : dict of str to ndarray
            ``pvs``, ``adl_vectors``, ``subtask_vectors``, ``force_vectors``,
            ``actuation_vectors`` (copies).
        """
        if not hasattr(self, "_lookup"):
            raise NotFittedError("this ReactiveRecall is not fitted yet; call fit(profile)")
        return recall_to_state(self)

    @classmethod
    def from_state(cls, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
                   ) -> ReactiveRecall:
        """Rebuild a fitted model from :meth:`to_state` output, with identical recalls.

        Raises
        ------
        ModelFormatError
            Naming the field or array (missing or extra entries, wrong dtype or shape, non-zero
            padding bits, unknown or repeated names, an inconsistent table, a checksum mismatch).
        """
        return recall_from_state(cls, meta, arrays)

    def save(self, directory: str | Path, *, force: bool = False,
             provenance: Mapping[str, Any] | None = None) -> Path:
        """Write the model into ``directory`` with :func:`shared_control.state.save_state`.

        The folder holds a checksummed manifest with the metadata and the arrays; it is written
        atomically and never through a symlink. ``force=True`` replaces a saved model.

        Returns
        -------
        pathlib.Path
            The directory.
        """
        meta, arrays = self.to_state()
        return save_state(directory, meta, arrays, kind=_KIND, force=force,
                          provenance=provenance)

    @classmethod
    def load(cls, directory: str | Path) -> ReactiveRecall:
        """Read a model written by :meth:`save`, validating it.

        Raises
        ------
        ModelFormatError
            Naming the folder and the field when it cannot be read or fails validation.
        """
        return cls.from_state(*load_state(directory, kind=_KIND))


def _read_profile(profile):
    """The profile's names and actuation table, checked for consistency."""
    try:
        adls = tuple(profile.adls)
        actuations = tuple(profile.actuations)
        safe = profile.safe_actuation
        subtasks = tuple((a, s) for a in adls for s in profile.subtasks(a))
        fi = np.array([bool(profile.is_force_independent(a, s)) for a, s in subtasks], dtype=bool)
        names = [[profile.actuation(a, s, f) for f in FORCE_STATES] for a, s in subtasks]
    except AttributeError as exc:
        raise TypeError(f"profile must provide the Profile interface: {exc}") from None
    if not adls or not subtasks or not actuations:
        raise ValueError("profile has no ADLs, sub-tasks or actuations: nothing to store")
    act_index = {a: k for k, a in enumerate(actuations)}
    if len(act_index) != len(actuations):
        raise ValueError(f"profile repeats actuation names: {list(actuations)}")
    if len(set(subtasks)) != len(subtasks):
        raise ValueError("profile repeats a sub-task within an ADL")
    table = np.empty((len(subtasks), len(FORCE_STATES)), dtype=np.intp)
    for i, row in enumerate(names):
        for j, act in enumerate(row):
            if act not in act_index:
                a, s = subtasks[i]
                raise UnknownLabelError(
                    f"actuation {act!r} of {a}/{s}/{FORCE_STATES[j]} is not in the profile's "
                    f"actuations")
            table[i, j] = act_index[act]
        if fi[i] and len(set(row)) != 1:
            a, s = subtasks[i]
            raise ValueError(f"sub-task {a}/{s} is flagged force-independent but its actuation "
                             f"changes with the force state: {row}")
    return adls, subtasks, fi, table, actuations, str(safe)
