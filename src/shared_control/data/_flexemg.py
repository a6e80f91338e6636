"""Loader of the flexemg recordings (Moin et al., ISCAS 2018) with the published filter chain.

Layout (see ``shared/data/flexemg/PROTOCOL.md``): a session folder holds trials ``NNN-0TT.mat``
(MATLAB v5) with ``raw`` (n_samples x 96 uint16 at 1 kHz; columns 1-64 are the electrodes) and a
struct ``p`` (``lsbmV``, ``labelnames``, ``numlabels``, ``sequence``, ``timerest``, ``timegest``).
The filter coefficients live in ``prefilter.mat`` next to the session folders.

Preprocessing of one trial (:func:`envelope`):

1. counts -> millivolts (``p.lsbmV``);
2. 60 Hz notch (Q = 50) and 4th-order Butterworth band-pass 1-200 Hz, both zero-phase
   (``scipy.signal.filtfilt``), with ``prefilter.mat``'s ``b1, a1`` / ``b2, a2`` or the same
   filters designed by scipy when the file is absent;
3. full-wave rectification;
4. causal 100-sample moving average (``b3``);
5. one frame every ``frame_samples`` (100) samples: frame ``k`` is the envelope at sample
   ``100 k + 99``, i.e. the mean of the rectified signal over samples ``100 k .. 100 k + 99``.

Labels: rest (class 0) for ``timerest`` samples, then each gesture of ``p.sequence`` for
``timegest`` samples, then rest to the end; names are lower case (``rest``, ``fist``,
``raise``, ``lower``, ``open``). Unused samples, as in the original code: ``0.2 * timegest``
samples on each side of every label transition, the first ``0.2 * timegest`` samples of the
recording and the last 3000 samples. A frame is used when its sample ``100 k + 99`` is.

Normalisation: each channel is mapped by ``(x - min) / (max - min)`` with the min and max over
the used frames of the training session (``normalization="self"``) or with a given pair
(``normalization=(train.channel_min, train.channel_max)``) for a test session.

The recordings do not fit :class:`shared_control.data.Trial` (no accelerometer, force states or
sub-task segments), so the loader returns its own typed records, :class:`FlexEMGTrial` inside a
:class:`FlexEMGSession`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import signal
from scipy.io import loadmat

from shared_control._numbers import check_number
from shared_control.errors import DataFormatError

__all__ = [
    "FLEXEMG_LABELS",
    "FlexEMGSession",
    "FlexEMGTrial",
    "envelope",
    "flexemg_windows",
    "load_flexemg",
    "load_flexemg_arraymap",
    "load_prefilter",
]

#: Class names in class-index order (0 is rest).
FLEXEMG_LABELS = ("rest", "fist", "raise", "lower", "open")

_N_EMG = 64
_FS_HZ = 1000.0
_TAIL_UNUSED = 3000
_TRIAL_RE = re.compile(r"^(\d+)-(\d+)\.mat$")


@dataclass(frozen=True)
class FlexEMGTrial:
    """One preprocessed flexemg trial.

    Attributes
    ----------
    file : str
        The ``.mat`` file it came from.
    subject, session : str
        Subject id (``"001"``) and session folder name (``"001-Session1Train"``).
    trial : int
        Trial number from the file name.
    emg : (n_frames, 64) float64
        Envelope frames (10 Hz), normalised as the session says.
    labels : (n_frames,) str
        Class name of each frame (:data:`FLEXEMG_LABELS`).
    used : (n_frames,) bool
        False for frames in the unused spans of the published protocol.
    sequence : tuple of str
        The order of the four gestures in this trial.
    frame_rate_hz : float
    """

    file: str
    subject: str
    session: str
    trial: int
    emg: np.ndarray = field(repr=False)
    labels: np.ndarray = field(repr=False)
    used: np.ndarray = field(repr=False)
    sequence: tuple[str, ...]
    frame_rate_hz: float = 10.0

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.emg.shape[0])


@dataclass(frozen=True)
class FlexEMGSession:
    """The trials of one session folder and the normalisation applied to them.

    Attributes
    ----------
    folder : str
    trials : list of FlexEMGTrial
    channel_min, channel_max : (64,) float64 or None
        The per-channel range used for min-max normalisation (None: not normalised).
    """

    folder: str
    trials: list[FlexEMGTrial]
    channel_min: np.ndarray | None = field(default=None, repr=False)
    channel_max: np.ndarray | None = field(default=None, repr=False)


def load_prefilter(path: str | Path | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Filter coefficients ``{"notch": (b, a), "bandpass": (b, a), "average": (b, a)}``.

    Read from ``prefilter.mat`` when ``path`` is given, else designed with scipy (60 Hz notch
    Q=50, 4th-order Butterworth 1-200 Hz at 1 kHz, 100-sample moving average), which match the
    file to 1e-11.
    """
    if path is None:
        return {
            "notch": signal.iirnotch(60.0, 50.0, fs=_FS_HZ),
            "bandpass": signal.butter(4, [1.0, 200.0], btype="band", fs=_FS_HZ),
            "average": (np.full(100, 0.01), np.array([1.0])),
        }

    path = Path(path)
    try:
        m = loadmat(path)
    except Exception as exc:
        raise DataFormatError(f"{path}: cannot read as a MATLAB file: {exc}") from None
    out = {}
    for key, (b, a) in {"notch": ("b1", "a1"), "bandpass": ("b2", "a2"),
                        "average": ("b3", "a3")}.items():
        if b not in m or a not in m:
            raise DataFormatError(f"{path}: missing filter coefficients {b!r}/{a!r}")
        bb = np.asarray(m[b], dtype=np.float64).ravel()
        aa = np.asarray(m[a], dtype=np.float64).ravel()
        if bb.size == 0 or aa.size == 0 or aa[0] == 0 or not (
                np.isfinite(bb).all() and np.isfinite(aa).all()):
            raise DataFormatError(f"{path}: invalid filter coefficients {b!r}/{a!r}")
        out[key] = (bb, aa)
    return out


def envelope(emg_mv: np.ndarray, filters: dict, frame_samples: int = 100) -> np.ndarray:
    """The published envelope of 1 kHz EMG ``(n_samples, n_channels)`` in mV, downsampled.

    Returns
    -------
    (n_samples // frame_samples, n_channels) float64
        Frame ``k`` is the filtered, rectified, moving-averaged signal at sample
        ``frame_samples * k + frame_samples - 1``.
    """
    x = signal.filtfilt(*filters["notch"], emg_mv, axis=0)
    x = signal.filtfilt(*filters["bandpass"], x, axis=0)
    x = signal.lfilter(*filters["average"], np.abs(x), axis=0)
    return np.ascontiguousarray(x[frame_samples - 1 :: frame_samples])


def _field(p, name: str, path: Path):
    if name not in (p.dtype.names or ()):
        raise DataFormatError(f"{path}: struct 'p' has no field {name!r}")
    return p[name][0, 0]


def _scalar(v, name: str, path: Path) -> float:
    a = np.asarray(v).ravel()
    if a.size != 1 or not np.issubdtype(a.dtype, np.number) or not np.isfinite(a[0]):
        raise DataFormatError(f"{path}: p.{name} must be one number, got {v!r}")
    return float(a[0])


def _read_trial(path: Path, filters: dict, frame_samples: int):
    try:
        m = loadmat(path)
    except Exception as exc:
        raise DataFormatError(f"{path}: cannot read as a MATLAB file: {exc}") from None
    if "raw" not in m or "p" not in m:
        raise DataFormatError(f"{path}: expected variables 'raw' and 'p', found "
                              f"{sorted(k for k in m if not k.startswith('__'))}")
    raw = m["raw"]
    if not isinstance(raw, np.ndarray) or raw.ndim != 2 or raw.shape[1] < _N_EMG or not (
            np.issubdtype(raw.dtype, np.number)):
        raise DataFormatError(
            f"{path}: 'raw' must be a numeric (n_samples, >= {_N_EMG}) matrix, got "
            f"{getattr(raw, 'shape', None)} {getattr(raw, 'dtype', None)}")
    p = m["p"]
    if not isinstance(p, np.ndarray) or p.dtype.names is None or p.size != 1:
        raise DataFormatError(f"{path}: 'p' must be a MATLAB struct")
    lsb = _scalar(_field(p, "lsbmV", path), "lsbmV", path)
    t_rest = int(_scalar(_field(p, "timerest", path), "timerest", path))
    t_gest = int(_scalar(_field(p, "timegest", path), "timegest", path))
    n_labels = int(_scalar(_field(p, "numlabels", path), "numlabels", path))
    names = [str(np.asarray(v).ravel()[0]).lower() for v in
             np.asarray(_field(p, "labelnames", path)).ravel()]
    seq = np.asarray(_field(p, "sequence", path)).ravel()
    if lsb <= 0 or t_rest <= 0 or t_gest <= 0:
        raise DataFormatError(f"{path}: p.lsbmV, p.timerest and p.timegest must be positive")
    if len(names) != n_labels:
        raise DataFormatError(f"{path}: p.labelnames has {len(names)} names, "
                              f"p.numlabels says {n_labels}")
    if seq.size == 0 or not np.issubdtype(seq.dtype, np.number) or np.any(seq < 1) or np.any(
            seq > n_labels) or np.any(seq != np.round(seq)):
        raise DataFormatError(f"{path}: p.sequence must hold gesture numbers 1..{n_labels}, "
                              f"got {seq.tolist()}")
    n = raw.shape[0]
    end_gest = t_rest + t_gest * seq.size
    if end_gest + _TAIL_UNUSED > n:
        raise DataFormatError(f"{path}: {n} samples, but the timeline needs {end_gest} plus "
                              f"{_TAIL_UNUSED} unused samples at the end")
    emg = raw[:, :_N_EMG].astype(np.float64) * lsb
    if not np.isfinite(emg).all():
        raise DataFormatError(f"{path}: 'raw' contains non-finite values")
    # Sample labels and the unused mask of the published protocol.
    label_idx = np.zeros(n, dtype=np.intp)
    for i, g in enumerate(seq.astype(np.intp)):
        label_idx[t_rest + i * t_gest : t_rest + (i + 1) * t_gest] = g
    guard = round(0.2 * t_gest)
    used = np.ones(n, dtype=bool)
    for edge in np.flatnonzero(np.diff(label_idx)) + 1:
        used[max(0, edge - guard) : edge + guard] = False
    used[:guard] = False
    used[n - _TAIL_UNUSED :] = False
    frames = envelope(emg, filters, frame_samples)
    at = np.arange(frames.shape[0]) * frame_samples + frame_samples - 1
    all_names = ["rest", *names]
    labels = np.array([all_names[i] for i in label_idx[at]], dtype=str)
    return frames, labels, used[at], tuple(names[g - 1] for g in seq.astype(np.intp))


def load_flexemg(folder: str | Path, *, prefilter: str | Path | None = "auto",
                 normalization="self", frame_samples: int = 100,
                 trials=None) -> FlexEMGSession:
    """Load and preprocess every trial ``NNN-0TT.mat`` of one flexemg session folder.

    Parameters
    ----------
    folder : path
        A session folder such as ``.../flexemg/001-Session1Train``.
    prefilter : path, "auto" or None
        ``prefilter.mat``; ``"auto"`` uses ``folder/../prefilter.mat`` when present and scipy's
        equivalent filters otherwise; ``None`` always designs them with scipy.
    normalization : "self", "none" or (min, max)
        ``"self"``: per-channel min-max over this session's used frames (for training data);
        a pair of ``(64,)`` arrays: the training session's range (for test data).
    frame_samples : int
        Samples (1 ms each) per output frame: 100 gives the published 100 ms frames.
    trials : iterable of int, optional
        Load only these trial numbers (``TT`` of ``NNN-0TT.mat``); all by default.

    Returns
    -------
    FlexEMGSession

    Raises
    ------
    DataFormatError
        Naming the file, for a missing folder, no trial files, or a malformed file.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFormatError(f"{folder}: not a directory")
    frame_samples = check_number(frame_samples, "frame_samples", low=1, integer=True)
    if isinstance(prefilter, str) and prefilter == "auto":
        cand = folder.parent / "prefilter.mat"
        filters = load_prefilter(cand if cand.is_file() else None)
    else:
        filters = load_prefilter(prefilter)
    files = sorted(f for f in folder.iterdir() if _TRIAL_RE.match(f.name))
    if not files:
        raise DataFormatError(f"{folder}: no trial files named NNN-0TT.mat")
    if trials is not None:
        wanted = {int(k) for k in trials}
        files = [f for f in files if int(_TRIAL_RE.match(f.name).group(2)) in wanted]
        if not files:
            raise DataFormatError(f"{folder}: none of trials {sorted(wanted)} found")
    trials = []
    for f in files:
        subj, num = _TRIAL_RE.match(f.name).groups()
        frames, labels, used, seq = _read_trial(f, filters, frame_samples)
        trials.append(FlexEMGTrial(file=str(f), subject=subj, session=folder.name,
                                   trial=int(num), emg=frames, labels=labels, used=used,
                                   sequence=seq, frame_rate_hz=1000.0 / frame_samples))
    lo = hi = None
    if isinstance(normalization, str):
        if normalization == "self":
            stacked = np.concatenate([t.emg[t.used] for t in trials])
            lo, hi = stacked.min(axis=0), stacked.max(axis=0)
        elif normalization != "none":
            raise ValueError(f"normalization must be 'self', 'none' or (min, max), "
                             f"got {normalization!r}")
    else:
        try:
            lo, hi = (np.asarray(v, dtype=np.float64) for v in normalization)
        except (TypeError, ValueError):
            raise ValueError("normalization must be 'self', 'none' or a (min, max) pair") from None
        if lo.shape != (_N_EMG,) or hi.shape != (_N_EMG,):
            raise ValueError(f"normalization min and max must have shape ({_N_EMG},)")
    if lo is not None:
        span = np.where(hi > lo, hi - lo, 1.0)
        trials = [FlexEMGTrial(file=t.file, subject=t.subject, session=t.session, trial=t.trial,
                               emg=(t.emg - lo) / span, labels=t.labels, used=t.used,
                               sequence=t.sequence, frame_rate_hz=t.frame_rate_hz)
                  for t in trials]
    return FlexEMGSession(folder=str(folder), trials=trials, channel_min=lo, channel_max=hi)


def load_flexemg_arraymap(path: str | Path) -> np.ndarray:
    """The electrode grid of ``arraymap.mat``: ``grid[r, c]`` is the channel (0-based column of
    ``FlexEMGTrial.emg``) at row ``r``, column ``c`` of the 16 x 4 array.

    Raises
    ------
    DataFormatError
        Naming the file, when it cannot be read or does not hold a 2-D map of distinct
        channel numbers 1..64.
    """
    path = Path(path)
    try:
        m = loadmat(path)
    except Exception as exc:
        raise DataFormatError(f"{path}: cannot read as a MATLAB file: {exc}") from None
    if "arraymap" not in m:
        raise DataFormatError(f"{path}: no variable 'arraymap'")
    a = np.asarray(m["arraymap"])
    if a.ndim != 2 or a.size == 0 or not np.issubdtype(a.dtype, np.number) or np.any(
            a != np.round(a)) or np.any(a < 1) or np.any(a > _N_EMG):
        raise DataFormatError(f"{path}: 'arraymap' must be a 2-D matrix of channel numbers "
                              f"1..{_N_EMG}")
    grid = a.astype(np.intp) - 1
    if np.unique(grid).size != grid.size:
        raise DataFormatError(f"{path}: 'arraymap' names a channel more than once")
    return grid


def flexemg_windows(session: FlexEMGSession, n_frames: int, step: int = 1,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Every window of ``n_frames`` consecutive used frames with a single label.

    Returns
    -------
    X : (n_windows, 64, n_frames) float64
    y : (n_windows,) str
    """
    xs, ys = [], []
    for t in session.trials:
        lab = t.labels
        for s in range(0, t.n_frames - n_frames + 1, step):
            seg = slice(s, s + n_frames)
            if t.used[seg].all() and (lab[seg] == lab[s]).all():
                xs.append(t.emg[seg].T)
                ys.append(lab[s])
    if not xs:
        return np.empty((0, _N_EMG, n_frames)), np.empty(0, dtype=str)
    return np.stack(xs), np.array(ys)
