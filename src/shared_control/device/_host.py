"""Build an export with the system C compiler and call it from Python (ctypes)."""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np

__all__ = ["CFLAGS", "REASON_BITS", "Decision", "HostLibrary", "build_host", "reason_names"]

#: Flags of the host build: strict C99, warnings as errors, no contraction of a * b + c into
#: a fused multiply-add (the Python side rounds every product); -O3 vectorises the word loops
#: of the bit-sliced counters (floating point is not reassociated without -ffast-math).
CFLAGS = ("-std=c99", "-O3", "-fPIC", "-shared", "-ffp-contract=off", "-Wall", "-Wextra",
          "-pedantic", "-Werror")

_I32 = ctypes.c_int32
_P = ctypes.c_void_p


class Decision(ctypes.Structure):
    """``sc_decision`` (sc.h): what ``sc_step`` decided for one frame."""

    _fields_ = [(name, ctypes.c_int32) for name in (
        "actuation", "safe", "reasons", "resting", "adl", "subtask", "last_subtask",
        "recalled", "force_state", "work")] + [
        (name, ctypes.c_double) for name in (
            "adl_confidence", "subtask_confidence", "intent_confidence", "recall_confidence")]

    def as_dict(self) -> dict:
        """The fields by name."""
        return {name: getattr(self, name) for name, _ in self._fields_}


#: The fail-safe reasons of ``control.REASONS`` that ``sc_step`` finds, by their bit in
#: ``sc_decision.reasons`` (the clock's reasons need timestamps, which the device has not).
REASON_BITS = {"warming_up": 0x1, "nan_emg": 0x2, "implausible_emg": 0x4, "stuck_emg": 0x8,
               "nan_acc": 0x10, "implausible_acc": 0x20, "unknown_force_state": 0x40,
               "degraded_window": 0x80, "no_subtask": 0x100, "protect_grip": 0x200,
               "low_confidence": 0x400}


def reason_names(bits: int) -> frozenset[str]:
    """The reasons of a ``sc_decision.reasons`` bit set."""
    return frozenset(k for k, b in REASON_BITS.items() if bits & b)


def build_host(export_dir, build_dir=None, compiler: str | None = None) -> Path:
    """Compile an export into a shared library; returns its path.

    Raises
    ------
    RuntimeError
        When no C compiler is found or the build fails (with the compiler's message).
    """
    src = Path(export_dir)
    cc = compiler or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler (cc) on PATH")
    out = Path(build_dir or src) / "libsc.so"
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, *CFLAGS, str(src / "sc.c"), str(src / "sc_model.c"), "-o", str(out), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"building {src} failed:\n{res.stderr.strip()}")
    return out


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_P)


class HostLibrary:
    """An export compiled for this machine, with one stream state.

    Parameters
    ----------
    export_dir : str or Path
        A folder written by :func:`export_controller`.
    build_dir : str or Path, optional
        Where the shared library goes (default: the export folder).
    """

    def __init__(self, export_dir, build_dir=None) -> None:
        self.export_dir = Path(export_dir)
        self.manifest = json.loads((self.export_dir / "sc_export.json").read_text())
        s = self.scalars = self.manifest["scalars"]
        self.path = build_host(export_dir, build_dir)
        lib = self.lib = ctypes.CDLL(str(self.path))
        for name, args in (("sc_reset", [_P]), ("sc_emg_reset", [_P])):
            getattr(lib, name).argtypes = args
            getattr(lib, name).restype = None
        sig = {"sc_step": [_P, _P, _P, _I32, _P], "sc_emg_push": [_P, _P],
               "sc_acc_push": [_P, _P], "sc_adl_vector": [_P, _P],
               "sc_adl_distances": [_P, _P, _P], "sc_adl_proba": [_P, _P],
               "sc_indicator": [_P, _I32, _P, _P],
               "sc_rocket_window": [_P, _I32, _P, _I32, _P, _P, _P],
               "sc_rocket": [_P, _I32, _P, _P, _P], "sc_rocket_proba": [_P, _I32, _P],
               "sc_stream_features": [_P, _I32, _P], "sc_stream_edges": [_P, _I32],
               "sc_stream_pending": [_P, _I32],
               "sc_recall": [_I32, _I32, _I32, _P, _P], "sc_state_bytes": []}
        for name, args in sig.items():
            getattr(lib, name).argtypes = args
            getattr(lib, name).restype = _I32
        lib.sc_encode_frame.argtypes = [_P, _P, _P]
        lib.sc_encode_frame.restype = None
        self.state_bytes = int(lib.sc_state_bytes())
        self._state = ctypes.create_string_buffer(self.state_bytes)
        self.nw = int(s["NW"])
        # step's frames go through these buffers: numpy's .ctypes of a new array costs
        # more per call (about 1.7 us) than copying 59 values
        self._emg = np.zeros(int(s["N_CH"]), dtype=np.float64)
        self._acc = np.zeros(3, dtype=np.float64)
        self._emg_p, self._acc_p = _P(self._emg.ctypes.data), _P(self._acc.ctypes.data)
        self._step = lib.sc_step
        self.reset()

    # ----------------------------------------------------------------- stream
    def reset(self) -> None:
        """A new stream (``sc_reset``)."""
        self.lib.sc_reset(self._state)

    def emg_reset(self) -> None:
        """Restart the EMG window only (``sc_emg_reset``)."""
        self.lib.sc_emg_reset(self._state)

    @staticmethod
    def _frame(x, n: int) -> np.ndarray:
        a = np.ascontiguousarray(x, dtype=np.float64)
        if a.shape != (n,):
            raise ValueError(f"frame must have shape ({n},), got {a.shape}")
        return a

    def emg_push(self, frame) -> int:
        """``sc_emg_push``: 0, or a negative error code."""
        frame = self._frame(frame, self.scalars["N_CH"])
        return int(self.lib.sc_emg_push(self._state, _ptr(frame)))

    def acc_push(self, frame) -> int:
        """``sc_acc_push``."""
        return int(self.lib.sc_acc_push(self._state, _ptr(self._frame(frame, 3))))

    def encode_frame(self, frame) -> np.ndarray:
        """The spatial hypervector of one EMG frame, uint32 words."""
        out = np.zeros(self.nw, dtype=np.uint32)
        self.lib.sc_encode_frame(self._state, _ptr(self._frame(frame, self.scalars["N_CH"])),
                                 _ptr(out))
        return out

    def adl_vector(self) -> np.ndarray | None:
        """The (partial) window vector of the ADL encoder, uint32 words; None before an n-gram."""
        out = np.zeros(self.nw, dtype=np.uint32)
        return out if self.lib.sc_adl_vector(self._state, _ptr(out)) == 0 else None

    def adl_distances(self) -> tuple[int, np.ndarray, np.ndarray]:
        """``(best ADL, distance to every prototype, best distance of every ADL)``."""
        p = np.zeros(self.scalars["N_PROTO"], dtype=np.int32)
        a = np.zeros(self.scalars["N_ADL"], dtype=np.int32)
        best = int(self.lib.sc_adl_distances(self._state, _ptr(p), _ptr(a)))
        return best, p, a

    def adl_proba(self) -> np.ndarray:
        """ADL probabilities (softmax of the similarities)."""
        out = np.zeros(self.scalars["N_ADL"], dtype=np.float64)
        r = self.lib.sc_adl_proba(self._state, _ptr(out))
        if r < 0:
            raise ValueError(f"sc_adl_proba: error {r}")
        return out

    def indicator(self, adl: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances to the ADL's indicator prototypes and P(last repetition) per sub-task."""
        lo, hi = self.manifest_ind_range(adl)
        d = np.zeros(max(hi - lo, 1), dtype=np.int32)
        p = np.zeros(self.scalars["MAX_SUB"], dtype=np.float64)
        r = self.lib.sc_indicator(self._state, int(adl), _ptr(d), _ptr(p))
        if r < 0:
            raise ValueError(f"sc_indicator: error {r}")
        return d[: hi - lo], p[: len(self.manifest["subtasks"][adl])]

    def manifest_ind_range(self, adl: int) -> tuple[int, int]:
        """The rows of ``adl``'s indicator prototypes."""
        starts = self._ind_starts()
        return int(starts[adl]), int(starts[adl + 1])

    def _ind_starts(self) -> np.ndarray:
        if not hasattr(self, "_starts"):
            arr = ctypes.cast(self.lib.sc_ind_start, ctypes.POINTER(ctypes.c_int16))
            self._starts = np.array([arr[i] for i in range(self.scalars["N_ADL"] + 1)])
        return self._starts

    def rocket_window(self, model: int, window) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """MiniRocket features, linear scores and label probabilities of one window
        ``(3, n_frames)``."""
        w = np.ascontiguousarray(window, dtype=np.float64)
        info = self.manifest["rockets"][model]
        f = np.zeros(info["n_features"], dtype=np.float32)
        sc = np.zeros(self.scalars["MAX_OUTPUTS"] + 1, dtype=np.float32)
        p = np.zeros(info["n_labels"], dtype=np.float32)
        r = self.lib.sc_rocket_window(self._state, int(model), _ptr(w), int(w.shape[-1]),
                                      _ptr(f), _ptr(sc), _ptr(p))
        if r < 0:
            raise ValueError(f"sc_rocket_window: error {r}")
        return f, sc, p

    def rocket(self, model: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`rocket_window` of the newest accelerometer frames pushed (``sc_rocket``)."""
        info = self.manifest["rockets"][model]
        f = np.zeros(info["n_features"], dtype=np.float32)
        sc = np.zeros(self.scalars["MAX_OUTPUTS"] + 1, dtype=np.float32)
        p = np.zeros(info["n_labels"], dtype=np.float32)
        r = self.lib.sc_rocket(self._state, int(model), _ptr(f), _ptr(sc), _ptr(p))
        if r < 0:
            raise ValueError(f"sc_rocket: error {r}")
        return f, sc, p

    def subtask_model(self, adl: int) -> int:
        """Index (into the manifest's ``rockets``) of the sub-task classifier of ``adl``."""
        arr = (ctypes.c_int16 * self.scalars["N_ADL"]).in_dll(self.lib, "sc_subtask_model")
        return int(arr[adl])

    def recall(self, adl: int, subtask: int, force_state: int) -> tuple[int, int, int]:
        """``(actuation index, best distance, second distance)``."""
        d1, d2 = ctypes.c_int32(), ctypes.c_int32()
        best = int(self.lib.sc_recall(int(adl), int(subtask), int(force_state),
                                      ctypes.byref(d1), ctypes.byref(d2)))
        if best < 0:
            raise ValueError(f"sc_recall: error {best}")
        return best, int(d1.value), int(d2.value)

    def rocket_proba(self, model: int) -> np.ndarray:
        """``sc_rocket_proba``: the label posterior (float64) of the newest frames pushed."""
        p = np.zeros(self.manifest["rockets"][model]["n_labels"], dtype=np.float64)
        r = self.lib.sc_rocket_proba(self._state, int(model), _ptr(p))
        if r < 0:
            raise ValueError(f"sc_rocket_proba: error {r}")
        return p

    def stream_features(self, slot: int, n_features: int) -> tuple[np.ndarray | None, int]:
        """The incremental MiniRocket features of stream ``slot`` (0 the current ADL's
        sub-task classifier, 1 its recent-motion one, 2 the ADL one) and how many frames of
        its window it recounted; ``(None, code)`` when it has no full window."""
        f = np.zeros(n_features, dtype=np.float32)
        r = int(self.lib.sc_stream_features(self._state, int(slot), _ptr(f)))
        return (f if r >= 0 else None), r

    def stream_edges(self, slot: int) -> int:
        """The dilations (bit ``j`` for dilation ``j``) whose left-end counts of stream
        ``slot``'s newest window were counted ahead, on an earlier frame (0: none, or
        ``slot`` 2, which is not counted ahead)."""
        return int(self.lib.sc_stream_edges(self._state, int(slot)))

    def stream_pending(self, slot: int) -> int:
        """The work still to do of a new ADL's refill of stream ``slot`` (0 or 1; in the
        units of ``fill_cost`` in ``sc.c``, positions times their kernels' terms): 0 once
        every cached position of its window is counted."""
        return int(self.lib.sc_stream_pending(self._state, int(slot)))

    def step(self, emg, acc, force_state: int) -> tuple[int, Decision]:
        """``sc_step``: its return code and the frame's :class:`Decision`.

        Raises
        ------
        ValueError
            When ``emg`` or ``acc`` is not one frame (shapes ``(N_CH,)`` and ``(3,)``).
        """
        # the shape check first: a copy into the buffer would broadcast a scalar silently
        if getattr(emg, "shape", None) != self._emg.shape:
            emg = self._frame(emg, self._emg.shape[0])
        if getattr(acc, "shape", None) != (3,):
            acc = self._frame(acc, 3)
        self._emg[:] = emg
        self._acc[:] = acc
        out = Decision()
        r = self._step(self._state, self._emg_p, self._acc_p, int(force_state),
                       ctypes.byref(out))
        return int(r), out
