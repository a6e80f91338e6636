"""The constant tables of a fitted controller, read through public attributes and ``to_state``.

Everything the C library needs is collected here as plain numpy arrays and integers
(:class:`Tables`); :mod:`shared_control.device._emit` writes them as C. Hypervectors become
packed 32-bit words (bit ``i`` in word ``i // 32``): the little-endian halves of the package's
uint64 words, so the same bits in the same order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shared_control.control import (
    HELD_FORCE_STATES,
    HOLD_CONFIRM_FRAMES,
    PROB_FLOOR,
    ActuationPolicy,
    ADLFilter,
    FrameTracker,
    RestWatch,
    SensorCheck,
)
from shared_control.data import FORCE_STATES
from shared_control.errors import ModelFormatError

__all__ = ["RocketTable", "Tables", "collect", "words32"]

#: Code of each derived channel group in the C library.
GROUP_CODES = {"raw": 0, "mstd": 1, "jerk": 2}
#: Index of the all-zero "no force bound" row of the recall force table.
_NO_FORCE = len(FORCE_STATES)
#: Bits the fixed-point products drop before they are summed (see ``_fixed_point``).
_SHIFT = 16


def words32(x: np.ndarray, dim: int) -> np.ndarray:
    """uint64 hypervectors ``(..., n_words)`` as ``(..., ceil(dim / 32))`` uint32 words."""
    a = np.ascontiguousarray(x, dtype=np.uint64)
    w = a.view("<u4") if a.dtype.byteorder in "=<|" else a.astype("<u8").view("<u4")
    return np.ascontiguousarray(w[..., : (int(dim) + 31) // 32], dtype=np.uint32)


@dataclass
class RocketTable:
    """One MiniRocket + linear classifier (a :class:`CompiledSubtask`) as arrays."""

    name: str
    window: int
    n_axes: int
    groups: list[int]
    std_frames: int
    dilations: np.ndarray
    n_features_per_dilation: np.ndarray
    n_channels_per_combination: np.ndarray
    channel_indices: np.ndarray
    biases: np.ndarray
    weight: np.ndarray  # (n_features, n_out) int32: the weights in units of 2^-shift
    offset: np.ndarray  # (n_out,) int64: the intercept in units of ``unit``
    unit: float  # 2^-(30 + shift - 16): the accumulator's unit
    cols: np.ndarray  # (n_classes,) column of each class among the labels
    n_labels: int
    kind: int  # 0 ridge, 1 logistic
    temperature: float

    @property
    def n_features(self) -> int:
        return int(self.biases.shape[0])

    @property
    def n_out(self) -> int:
        return int(self.offset.shape[0])

    @property
    def n_in(self) -> int:
        return self.n_axes * len(self.groups)


@dataclass
class Tables:
    """Every constant of the C library (see :func:`collect`)."""

    scalars: dict = field(default_factory=dict)
    arrays: dict = field(default_factory=dict)
    rockets: list[RocketTable] = field(default_factory=list)
    adl_names: list[str] = field(default_factory=list)
    subtask_names: list[list[str]] = field(default_factory=list)
    actuation_names: list[str] = field(default_factory=list)


def _rocket(model, name: str, window: int) -> RocketTable:
    ncpc, cidx, dil, nfpd, biases = (np.asarray(p) for p in model.parameters)
    scale = np.asarray(model.scale, dtype=np.float64)
    coef = np.asarray(model.coef, dtype=np.float64)
    coef_t = coef.T / scale[:, None]
    offset = np.asarray(model.intercept, dtype=np.float64) - (model.mean / scale) @ coef.T
    weight, off, unit = _fixed_point(coef_t, offset, name)
    index = {c: i for i, c in enumerate(model.labels)}
    if int(model.n_axes) != 3:
        raise ModelFormatError(f"{name}: the C library reads 3 accelerometer axes, the "
                               f"classifier {model.n_axes}")
    if window < int(model.min_frames):
        raise ModelFormatError(f"{name}: window of {window} frames, the kernels need "
                               f"{model.min_frames}")
    return RocketTable(
        name=name, window=int(window), n_axes=int(model.n_axes),
        groups=[GROUP_CODES[f] for f in model.features], std_frames=int(model.std_frames),
        dilations=dil.astype(np.int32), n_features_per_dilation=nfpd.astype(np.int32),
        n_channels_per_combination=ncpc.astype(np.int32),
        channel_indices=cidx.astype(np.int32), biases=biases.astype(np.float32),
        weight=weight, offset=off, unit=unit,
        cols=np.array([index[c] for c in model.classes], dtype=np.int16),
        n_labels=len(model.labels), kind=0 if model.kind == "ridge" else 1,
        temperature=float(model.temperature))


def _fixed_point(coef_t: np.ndarray, offset: np.ndarray, name: str):
    # The linear map in fixed point: weights W = round(w 2^t) in int32 (t puts the largest at
    # 2^30), the intercept in the accumulator's unit 2^-(30 + t - 16). A feature is a float32
    # in [0, 1], exactly F 2^-30 with an integer F, so the device sums (F W) >> 16 in int64.
    # float32 weights were not enough: the ridge's terms cancel thousands-fold
    # (docs/device.md, numeric formats).
    big = float(np.abs(coef_t).max())
    t = 30 - (int(np.ceil(np.log2(big))) if big > 0 else 0)
    weight = np.round(coef_t * 2.0 ** t)
    unit_exp = 30 + t - _SHIFT
    off = np.round(offset * 2.0 ** unit_exp)
    bound = float(np.abs(off).max()) + 2.0 ** (30 - _SHIFT) * float(np.abs(weight).sum(0).max())
    if not (np.abs(weight).max() < 2.0 ** 31 and bound < 2.0 ** 62):
        raise ModelFormatError(f"{name}: the linear map does not fit the int64 accumulator")
    return (np.ascontiguousarray(weight, dtype=np.int32), off.astype(np.int64),
            float(2.0 ** -unit_exp))


def _prototypes(clf) -> tuple[np.ndarray, np.ndarray]:
    # The binary prototype of each of clf.classes_ (zeros and present=0 for a class without
    # examples: the Python classifier gives it similarity 0, i.e. distance D).
    mem = clf.memory_
    protos = np.zeros((len(clf.classes_), mem.prototypes.shape[1]), dtype=np.uint64)
    present = np.zeros(len(clf.classes_), dtype=np.uint8)
    for row, k in enumerate(mem.classes):
        protos[int(k)] = mem.prototypes[row]
        present[int(k)] = 1
    return protos, present


def _recall(rc, adls: list[str], subtasks: list[list[str]], dim: int) -> dict:
    # Layer 3: program vectors, the (ADL ^ sub-task) keys, force and actuation vectors and the
    # route (which PV, which force row) of every (sub-task, force state) query.
    pairs = [tuple(p) for p in rc.subtasks_]
    row_of = {p: i for i, p in enumerate(pairs)}
    adl_index = {a: k for k, a in enumerate(rc.adls_)}
    sub_adl = np.array([adl_index[a] for a, _ in pairs], dtype=np.intp)
    keys = rc.adl_vectors_[sub_adl] ^ rc.subtask_vectors_
    forces = np.zeros((len(FORCE_STATES) + 1, rc.pvs_.shape[1]), dtype=np.uint64)
    forces[: len(FORCE_STATES)] = rc.force_vectors_
    variant = rc.variant
    fi = np.asarray(rc.force_independent_, dtype=bool)
    n = len(pairs)
    route_pv = np.zeros((n, len(FORCE_STATES)), dtype=np.int16)
    route_f = np.zeros((n, len(FORCE_STATES)), dtype=np.int16)
    for i in range(n):
        for j in range(len(FORCE_STATES)):
            if variant == "naive" or not fi[i]:
                f = j
            else:
                f = 0 if variant == "pruned" else _NO_FORCE
            if variant in ("naive", "pruned"):
                p = 0
            elif variant == "two_pv":
                p = 1 if fi[i] else 0
            else:
                p = int(sub_adl[i])
            route_pv[i, j], route_f[i, j] = p, f
    max_sub = max(len(s) for s in subtasks)
    rows = np.zeros((len(adls), max_sub), dtype=np.int16)
    for a, (adl, subs) in enumerate(zip(adls, subtasks, strict=True)):
        for s, name in enumerate(subs):
            rows[a, s] = row_of[(adl, name)]
    rdim = int(rc.dim_)
    return {"r_pvs": words32(rc.pvs_, rdim), "r_keys": words32(keys, rdim),
            "r_forces": words32(forces, rdim), "r_act": words32(rc.actuation_vectors_, rdim),
            "r_route_pv": route_pv, "r_route_f": route_f, "r_row": rows, "r_dim": rdim}


def collect(controller) -> Tables:
    """The tables of a fitted :class:`~shared_control.control.SharedController`.

    Raises
    ------
    ModelFormatError
        For a model the C library cannot express (not 3 accelerometer axes, a window too short
        for its kernels, more n-grams per window than the bit counters hold).
    """
    layers = controller.layers_
    rec = layers.adl_recognizer
    clf = rec.classifier_
    prof = controller.profile
    _, arr = clf.to_state()
    dim = int(clf.dim)
    adls = [str(a) for a in layers.adls]
    subtasks = [list(prof.subtasks(a)) for a in adls]
    window = int(controller.window_frames)
    ngram = int(clf.ngram)
    low, high = arr["channel_low"], arr["channel_high"]
    span = high - low
    inv_span = np.where(span > 0, 1.0 / np.where(span > 0, span, 1.0), 0.0)
    protos, present = _prototypes(clf)
    proto_adl = np.searchsorted(np.asarray(rec.classes_), rec.prototype_adl_).astype(np.int16)
    # the EMG last-repetition indicators, grouped by ADL
    ind_protos, ind_sub, ind_last, ind_present, starts = [], [], [], [], [0]
    for a, adl in enumerate(adls):
        ind = rec.indicators_.get(adl)
        if ind is not None:
            p, pres = _prototypes(ind)
            for k, name in enumerate(ind.classes_):
                sub, last = str(name).rsplit("::", 1)
                ind_protos.append(p[k])
                ind_present.append(pres[k])
                ind_sub.append(subtasks[a].index(sub) if sub in subtasks[a] else -1)
                ind_last.append(int(last == "1"))
        starts.append(len(ind_protos))
    nw64 = protos.shape[1]
    if not ind_protos:  # C wants at least one row
        ind_protos, ind_sub, ind_last, ind_present = [np.zeros(nw64, np.uint64)], [-1], [0], [0]
    min_frames = int(rec.stream(window).min_frames)
    w0 = window if controller.warmup_frames is None else int(controller.warmup_frames)
    n_ngrams = window - ngram + 1
    if n_ngrams > 65535 or window < ngram:
        raise ModelFormatError(f"window of {window} frames with n-grams of {ngram}: the C "
                               "bit counters hold 1 to 65535 n-grams")
    # the accelerometer classifiers: the sub-task, recent-motion and ADL ones
    rockets: list[RocketTable] = []
    sub_model, recent_model = [], []
    sub_window = min(int(layers.subtask_window_frames), window)
    for adl in adls:
        m = layers.per_adl[adl]
        sub_model.append(len(rockets))
        rockets.append(_rocket(m.subtask, f"subtask/{adl}", sub_window))
        if m.recent is not None:
            recent_model.append(len(rockets))
            rockets.append(_rocket(m.recent, f"recent/{adl}", int(layers.recent_window_frames)))
        else:
            recent_model.append(-1)
    acc_adl = -1
    if layers.acc_adl_model is not None:
        acc_adl = len(rockets)
        rockets.append(_rocket(layers.acc_adl_model, "acc_adl", int(rec.window_frames)))
    levels = arr["level_vectors"]
    if levels.shape[0] == 0:
        levels = np.zeros((1, nw64), dtype=np.uint64)
    miss = clf.missing_value
    t = Tables(rockets=rockets, adl_names=adls, subtask_names=subtasks,
               actuation_names=[str(x) for x in layers.recall_model.actuations_])
    t.scalars = {
        "DIM": dim, "NW": (dim + 31) // 32, "N_CH": int(clf.n_channels_),
        "N_LEVELS": int(clf.n_levels_), "N_LEVEL_ROWS": int(levels.shape[0]),
        "ENCODER": 0 if clf.encoder == "weighted" else 1,
        "ANCHOR_Q": int(arr["anchor_weight"]), "USE_MISSING": int(miss is not None),
        "MISSING": 0.0 if miss is None else float(miss), "NGRAM": ngram, "WINDOW": window,
        "N_NGRAMS": n_ngrams, "IND_FRAMES": int(rec.indicator_frames),
        "IND_NGRAM": int(rec.indicator_ngram),
        "SPATIAL_RING": max(ngram, int(rec.indicator_frames)),
        "EMG_MIN_FRAMES": min_frames, "WARMUP": max(w0, min_frames),
        "EVERY": int(controller.subtask_every_frames),
        "REFILL": int(controller.refill_frames),
        "ADL_EVERY": int(controller.adl_every_frames), "N_PROTO": int(protos.shape[0]),
        "N_ADL": len(adls),
        "N_IND": len(ind_protos), "ADL_TEMPERATURE": float(rec.temperature),
        "IND_TEMPERATURE": float(rec.temperature), "N_ROCKET": len(rockets),
        "ACC_ADL_MODEL": acc_adl, "MAX_SUB": max(len(s) for s in subtasks),
        "ACC_RING": max(r.window for r in rockets),
        "MAX_IN": max(r.n_in for r in rockets),
        "MAX_DIL": max(int(np.max(r.dilations)) for r in rockets),
        "MAX_FEATURES": max(r.n_features for r in rockets),
        "MAX_OUTPUTS": max(max(r.n_out, len(r.cols)) for r in rockets),
    }
    # the three MiniRocket streams (sub-task, recent motion, ADL): the window and features
    # of the largest model each may hold
    for k, idx in enumerate((sub_model, recent_model, [acc_adl])):
        held = [rockets[i] for i in idx if i >= 0]
        t.scalars[f"S{k}_RING"] = max([r.window for r in held], default=1)
        t.scalars[f"S{k}_F"] = max([r.n_features for r in held], default=1)
        t.scalars[f"S{k}_FW"] = (t.scalars[f"S{k}_F"] + 31) // 32
    stds = {r.std_frames for r in rockets if GROUP_CODES["mstd"] in r.groups}
    if len(stds) > 1:
        raise ModelFormatError(f"the MiniRocket classifiers use moving stds over different "
                               f"frame counts {sorted(stds)}; the C library shares one")
    t.scalars["STD_FRAMES"] = min(stds.pop() if stds else 1, t.scalars["ACC_RING"])
    # bit-sliced counters: enough planes for the largest count of one unweighted bundle (the
    # level encoder's channels, the indicator's and the change watch's n-grams)
    watch = getattr(controller.adl_tracker_, "change_frames", None) or 0
    most = int(clf.n_channels_) if clf.encoder != "weighted" else 0
    most = max(most, int(rec.indicator_frames), int(watch), 1)
    t.scalars["PLANES"] = most.bit_length() + 1  # one more: the carry-save top carry
    # the weighted spatial encoder sums the levels by table: per dimension, which inputs
    # (the channels, the anchor, then the spatial tie vector as an input of weight 1/2)
    # have the bit set, in blocks of WB_BITS inputs (the last block takes up to one more),
    # each as its index into the frame's table of subset sums (block * 2^WB_BITS + the
    # block's bits), one uint16 per (dimension, block)
    weighted = clf.encoder == "weighted"
    wb = 10
    n_in = int(clf.n_channels_) + 2
    nb = -(-(n_in - 1) // wb) if weighted else 1
    last = n_in - (nb - 1) * wb if weighted else 1
    wmax = int(clf.n_channels_) * (int(clf.n_levels_) - 1) + int(arr["anchor_weight"])
    t.scalars.update({"WB_BITS": wb, "WB_BLOCKS": nb, "WB_LAST": last,
                      "WB_ENTRIES": ((nb - 1) << wb) + (1 << last),
                      "WB_WIDE": int(wmax > 32767)})
    if weighted:
        if ((nb - 1) << wb) + (1 << last) > 65536:
            raise ModelFormatError(f"{int(clf.n_channels_)} EMG channels: the spatial "
                                   f"pattern's indices do not fit uint16")
        rows = np.concatenate([words32(arr["channel_vectors"], dim),
                               words32(arr["anchor_vector"], dim)[None, :],
                               words32(arr["spatial_tie"], dim)[None, :]])
        bits = np.unpackbits(rows.view(np.uint8), axis=1, bitorder="little")  # (n_in, NW*32)
        bits = bits.astype(np.int64)
        idx = np.zeros((bits.shape[1], nb), dtype=np.int64)
        for b in range(nb):
            blk = bits[b * wb: b * wb + (wb if b < nb - 1 else last)]
            idx[:, b] = (blk * (1 << np.arange(blk.shape[0]))[:, None]).sum(axis=0) + (b << wb)
        spatial_pattern = idx.astype(np.uint16)
    else:
        spatial_pattern = np.zeros((1, 1), dtype=np.uint16)
    rc = _recall(layers.recall_model, adls, subtasks, dim)
    rdim = rc.pop("r_dim")
    t.scalars.update({"R_DIM": rdim, "R_NW": (rdim + 31) // 32,
                      "R_NPV": int(rc["r_pvs"].shape[0]), "R_NSUB": int(rc["r_keys"].shape[0]),
                      "N_ACT": int(rc["r_act"].shape[0])})
    t.arrays = {
        "channel_low": np.asarray(low, dtype=np.float64),
        "inv_span": np.asarray(inv_span, dtype=np.float64),
        # the weighted encoder reads its channel vectors from spatial_pattern
        "channel_vectors": words32(arr["channel_vectors"], dim) if not weighted
        else np.zeros((1, 1), dtype=np.uint32),
        "level_vectors": words32(levels, dim),
        "anchor": words32(arr["anchor_vector"], dim),
        "spatial_pattern": spatial_pattern,
        "spatial_tie": words32(arr["spatial_tie"], dim),
        "window_tie": words32(arr["window_tie"], dim),
        "protos": words32(protos, dim), "proto_adl": proto_adl, "proto_present": present,
        "ind_start": np.asarray(starts, dtype=np.int16),
        "ind_protos": words32(np.stack(ind_protos), dim),
        "ind_sub": np.asarray(ind_sub, dtype=np.int16),
        "ind_last": np.asarray(ind_last, dtype=np.uint8),
        "ind_present": np.asarray(ind_present, dtype=np.uint8),
        "n_subtasks": np.array([len(s) for s in subtasks], dtype=np.int16),
        "subtask_model": np.asarray(sub_model, dtype=np.int16),
        "recent_model": np.asarray(recent_model, dtype=np.int16),
        **rc,
    }
    _session(controller, t)
    return t


def _check_parts(controller) -> None:
    # The C library ports the default trackers only; anything else is refused by name.
    for name, kind in (("adl_tracker_", ADLFilter), ("subtask_tracker_", FrameTracker),
                       ("sensor_check_", SensorCheck), ("actuation_policy_", ActuationPolicy),
                       ("rest_watch_", RestWatch)):
        part = getattr(controller, name, None)
        if type(part) is not kind:
            raise ModelFormatError(f"the C library runs {kind.__name__} as "
                                   f"{name.rstrip('_')}, the controller has "
                                   f"{type(part).__name__}")


def _session(controller, t: Tables) -> None:
    # The stream constants of ControllerSession.step: the ADL filter, the frame tracker of
    # every ADL (gamma-duration hazards, DBN moves, evidence tables), the EMG sub-task models,
    # the sensor limits, the rest watch and the actuation policy. They are read from the
    # objects a session is built from (the controller's stream plan and the runs it starts),
    # so the C tables hold exactly what the Python session computes with.
    _check_parts(controller)
    plan = controller.session()._plan
    layers = plan.layers
    adls = t.adl_names
    n_adl, max_sub = len(adls), int(t.scalars["MAX_SUB"])
    acts = t.actuation_names
    index = {a: i for i, a in enumerate(acts)}

    def act(name, what):
        if name is None:
            return -1
        if name not in index:
            raise ModelFormatError(f"the {what} actuation {name!r} is not one layer 3 recalls")
        return index[name]

    filt = plan.adl_tracker.start(n_adl)
    runs = []
    for a in adls:
        run = plan.subtask_tracker.start(plan.view(a), plan.timing)
        if not hasattr(run, "hazard"):
            raise ModelFormatError(f"ADL {a!r}: the C library tracks sub-tasks with learned "
                                   "duration spreads (Layers.duration_std); this model has none")
        runs.append(run)
    n_ticks = [int(r.hazard.shape[1]) for r in runs]
    big_t = max(n_ticks)
    f8 = np.float64
    initial = np.zeros((n_adl, max_sub), f8)
    cprior = np.ones((n_adl, max_sub), f8)
    rprior = np.ones((n_adl, max_sub), f8)
    weights = np.zeros((n_adl, 4), f8)
    force = np.ones((n_adl, max_sub, len(FORCE_STATES)), f8)
    own = np.ones((n_adl, max_sub, len(FORCE_STATES)), f8)
    held = np.ones((n_adl, max_sub, 2), f8)
    # the frame tracker's joint belief runs in float (the Cortex-M4's FPU)
    hazard = np.zeros((n_adl, max_sub * big_t), np.float32)
    move = np.zeros((n_adl, max_sub, max_sub), np.float32)
    letgo = np.full((n_adl, max_sub), -1, np.int16)
    armed_on = np.zeros(n_adl, np.uint8)
    n_ch = int(t.scalars["N_CH"])
    e_ncls = np.zeros(n_adl, np.int16)
    e_cols = np.full((n_adl, max_sub), -1, np.int16)
    e_coef = np.zeros((n_adl, max_sub, n_ch), f8)
    e_icpt = np.zeros((n_adl, max_sub), f8)
    e_prior = np.ones((n_adl, max_sub), f8)
    release = np.zeros((n_adl, max_sub), np.uint8)
    floors = set()
    for a, (adl, run) in enumerate(zip(adls, runs, strict=True)):
        v, n = run.view, len(run.view.labels)
        initial[a, :n] = v.initial
        cprior[a, :n] = run._class_prior
        if run._recent_prior is not None:
            rprior[a, :n] = run._recent_prior
        weights[a] = (run.force_weight, run.emg_weight, run.held_weight, run.recent_weight)
        # the force and hold terms raised to their weights here, with numpy's power as the
        # session raises them (so the device does no pow for them)
        if run.force is not None:
            force[a, :n] = np.asarray(run.force, f8) ** run.force_weight
            own[a, :n] = np.asarray(run._own, f8) ** run.force_weight
        if run._armed is not None:
            armed_on[a] = 1
            letgo[a, :n] = v.letgo_after
        if v.held is not None:
            held[a, :n] = np.asarray(v.held, f8) ** run.held_weight
        hazard[a, : n * n_ticks[a]] = run.hazard.ravel()
        move[a, :n, :n] = run._move
        em = layers.per_adl[adl].emg_subtask
        if em is not None and run.emg_weight > 0.0:
            cols, prior, _ = layers._emg_cols[adl]
            k = len(cols)
            e_ncls[a] = k
            e_cols[a, :k] = cols
            e_coef[a, :k] = em.coef_
            e_icpt[a, :k] = em.intercept_
            e_prior[a, :k] = prior
            floors.add(float(em.floor))
        rel = plan.policy.release.get(adl, frozenset())
        for s, name in enumerate(v.labels):
            release[a, s] = name in rel
    if len(floors) > 1:
        raise ModelFormatError(f"the EMG sub-task models use different floors {sorted(floors)}")
    emg_frames = int(plan.newest_frames) if floors else 0
    sensors = plan.sensor_check.start(layers.sensor_ranges())
    emg_floor = floors.pop() if floors else 1.0
    # the EMG sub-task model in fixed point (integer multiply-adds on the Cortex-M4, where
    # double is software): a frame's log level v (logf) is the integer trunc(v 2^S), its
    # channel's sum over the newest frames fits int32 (S from the largest |log| a checked
    # frame can give), and the discriminant's coefficients over the frame count are int32
    # W = round(c 2^t / frames), t putting the largest of the class at 2^30; z = sum((F W) >> 16)
    # 2^-(S + t - 16) + intercept. The truncation (2^-S) is below logf's own rounding.
    emg_shift = 0
    e_weight = np.zeros(e_coef.shape, np.int32)
    e_unit = np.ones((n_adl, max_sub), f8)
    if emg_frames:
        top = min(float(sensors.emg_hi), float(np.finfo(np.float32).max))
        bound = max(abs(np.log(emg_floor)), abs(np.log(top))) * (1 + 1e-6)
        emg_shift = int(np.floor(np.log2((2.0 ** 31 - 1) / (emg_frames * bound))))
        for a, c in np.ndindex(e_coef.shape[:2]):
            w = e_coef[a, c] / emg_frames
            wmax = float(np.abs(w).max())
            t_ac = int(np.floor(np.log2(2.0 ** 30 / wmax))) if wmax > 0 else 0
            e_weight[a, c] = np.round(w * 2.0 ** t_ac).astype(np.int32)
            e_unit[a, c] = 2.0 ** -(emg_shift + t_ac - 16)
    window = int(t.scalars["WINDOW"])
    longest = max([emg_frames] + [r.window for r in t.rockets])
    if longest > window:
        raise ModelFormatError(f"a classifier reads {longest} frames, more than the "
                               f"controller's window of {window}")
    rest = plan.rest_watch.start(plan.rest_level)
    pol = plan.policy
    watch = filt.watch
    opening = np.array([a in pol.opening for a in acts], np.uint8)
    watch_grams = 0 if watch is None else int(watch[0]) - t.scalars["NGRAM"] + 1
    if watch_grams > t.scalars["N_NGRAMS"]:
        raise ModelFormatError(f"the change watch reads {int(watch[0])} frames, more than the "
                               f"window of {window}")
    t.scalars.update({
        "N_TICKS": big_t, "FLOOR": float(runs[0].floor), "PROB_FLOOR": float(PROB_FLOOR),
        "PERIOD": int(plan.timing.period), "ADL_PERIOD": int(plan.timing.adl_period),
        "SWITCH": float(filt.switch), "HELD_SWITCH": float(filt.held_switch),
        "HOLD_RULE": int(filt.hold_rule), "ACC_WEIGHT": float(filt.acc_weight),
        "WATCH_FRAMES": 0 if watch is None else int(watch[0]),
        "WATCH_CONFIDENCE": 1.0 if watch is None else float(watch[1]),
        # the change watch's running n-gram counts: bit planes for counts up to its n-grams
        "WATCH_PLANES": max(watch_grams, 1).bit_length(),
        "EMG_FRAMES": emg_frames, "EMG_RING": max(emg_frames, 1),
        "EMG_FLOOR": emg_floor, "EMG_SCALE": float(2.0 ** emg_shift),
        "EMG_HI": float(sensors.emg_hi), "ACC_HI": float(sensors.acc_hi),
        "ACC_STEP": float(sensors.acc_step), "STUCK_FRAMES": int(sensors.stuck_frames),
        "REST_ON": int(rest is not None),
        "REST_THRESHOLD": 0.0 if rest is None else float(rest.threshold),
        "REST_ENTER": 1 if rest is None else int(rest._enter),
        "REST_EXIT": 1 if rest is None else int(rest._exit),
        "REST_RING": 1 if rest is None else max(int(rest._enter), int(rest._exit)),
        "MAX_HELD": int(plan.max_held_frames), "HOLD_CONFIRM": int(HOLD_CONFIRM_FRAMES),
        "SAFE_ACT": act(pol.safe, "safe"), "REST_ACT": act(pol.rest_actuation, "rest"),
        "FIRST_ACT": act(pol.first, "start"), "PROTECT": int(pol.protect),
        "RELEASE_CONF": float(pol.release_conf),
        "TH_ADL": float(pol.thresholds["adl"]), "TH_SUB": float(pol.thresholds["subtask"]),
        "TH_INT": float(pol.thresholds["intent"]), "TH_REC": float(pol.thresholds["recall"]),
    })
    if [FORCE_STATES.index(x) for x in HELD_FORCE_STATES] != [2, 3]:
        raise ModelFormatError("the C library holds an object in force states 2 and 3 "
                               f"(slipping, gripping), this build in {HELD_FORCE_STATES}")
    t.arrays.update({
        "t_nticks": np.asarray(n_ticks, np.int16), "t_initial": initial, "t_cprior": cprior,
        "t_rprior": rprior, "t_weights": weights, "t_force": force, "t_own": own,
        "t_held": held, "t_hazard": hazard, "t_move": move, "t_letgo": letgo,
        "t_armed_on": armed_on, "e_ncls": e_ncls, "e_cols": e_cols, "e_weight": e_weight,
        "e_unit": e_unit, "e_icpt": e_icpt, "e_prior": e_prior, "p_opening": opening,
        "p_release": release,
    })

