"""Frame-by-frame decision streams of a small fixed twin, the reference for refactors.

``python tests/control/golden.py`` writes ``tests/control/data/golden_decisions.npz`` from the
current code; ``test_golden.py`` replays the same streams and compares every frame. Regenerate
the file only for a change that is meant to alter decisions, and say by how much in the commit.

The streams: one user, three ADLs (a repeated sub-task, a held object, a let-go), fitted on
trials 0 and 1 at D = 1024 with 168 MiniRocket kernels; trial 2 of each ADL after a reset, the
three back to back without a reset, and one trial with injected faults (NaN EMG, a gap, a
repeated timestamp, an unknown force state). Two settings: the defaults and the paper's
baselines (``SegmentTracker`` with ``ADLHysteresis``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ADLS = ("open_jar", "drink_from_cup", "tie_shoelaces")
DIM = 1024
N_KERNELS = 168
ACC_ADL_KERNELS = 168
PATH = Path(__file__).parent / "data" / "golden_decisions.npz"
TEXT_FIELDS = ("actuation", "reason", "adl", "last_subtask", "subtask", "recalled_actuation",
               "force_state", "unsure")
FLOAT_FIELDS = ("adl_confidence", "subtask_confidence", "intent_confidence",
                "recall_confidence", "confidence")


def settings() -> dict[str, dict]:
    """Controller parameters of each recorded setting (besides the small sizes)."""
    from shared_control.control import ADLHysteresis, SegmentTracker

    return {"default": {},
            "baselines": {"subtask_tracker": SegmentTracker(), "adl_tracker": ADLHysteresis()}}


def dataset():
    from shared_control.data import default_profile
    from shared_control.data.synthetic import generate

    profile = default_profile()
    return profile, generate(profile, n_subjects=1, n_trials=3, seed=0, adls=list(ADLS))


def fit(profile, data, params: dict):
    """The controller of one setting, its layers fitted with fixed sizes (those of the
    recording: every evidence model, 168 kernels for the sub-task and accelerometer ADL
    classifiers, 2,000 for the recent-motion one)."""
    from shared_control.control import SharedController, fit_layers

    probe = SharedController(profile, dim=DIM, n_kernels=N_KERNELS, random_state=0, **params)
    kw = probe.layer_params() | {"acc_adl_kernels": ACC_ADL_KERNELS, "recent_kernels": 2_000,
                                 "emg_subtask_frames": 5, "recent_window_frames": 30}
    layers = fit_layers(profile, data.select(trials=[0, 1]), **kw)
    return SharedController.from_layers(profile, layers, dim=DIM, n_kernels=N_KERNELS,
                                        random_state=0, **params)


def streams(data) -> dict[str, list[tuple]]:
    """Every stream as a list of ``(emg, acc, force_state, timestamp_s, reset_before)``."""
    tests = {t.adl: t for t in data.select(trials=[2]).trials}
    out: dict[str, list[tuple]] = {}
    for adl in ADLS:
        t = tests[adl]
        out[f"trial_{adl}"] = [(t.emg[i], t.acc[i], str(t.force_state[i]), i * 0.05, i == 0)
                               for i in range(t.n_frames)]
    session, clock = [], 0
    for adl in ADLS:
        t = tests[adl]
        for i in range(t.n_frames):
            session.append((t.emg[i], t.acc[i], str(t.force_state[i]), clock * 0.05,
                            clock == 0))
            clock += 1
    out["session"] = session
    t = tests[ADLS[0]]
    faulty = []
    for i in range(t.n_frames):
        emg, fs, ts = t.emg[i].copy(), str(t.force_state[i]), i * 0.05
        if i % 97 == 50:
            emg[3] = np.nan
        if 300 <= i < 306:
            continue  # a gap of six frames
        if i == 400:
            faulty.append((emg, t.acc[i], fs, ts - 0.05, False))  # repeated timestamp
        if i == 500:
            fs = "squeezing"
        faulty.append((emg, t.acc[i], fs, ts, i == 0))
    out["faults"] = faulty
    return out


def record(controller, stream: list[tuple]) -> dict[str, np.ndarray]:
    """The decisions of ``controller`` on ``stream`` as text and float columns."""
    rows = []
    session = controller.session()
    for emg, acc, fs, ts, reset in stream:
        if reset:
            session.reset()
        rows.append(session.step(emg, acc, fs, timestamp_s=ts))
    text = np.array([[("+".join(d.unsure) if f == "unsure" else str(getattr(d, f)))
                      for f in TEXT_FIELDS] + [str(d.safe)] for d in rows], dtype=np.str_)
    num = np.array([[getattr(d, f) for f in FLOAT_FIELDS] for d in rows], dtype=np.float64)
    return {"text": text, "num": num}


def record_all() -> dict[str, np.ndarray]:
    profile, data = dataset()
    named = streams(data)
    out = {}
    for name, params in settings().items():
        ctrl = fit(profile, data, params)
        for key, stream in named.items():
            rec = record(ctrl, stream)
            out[f"{name}/{key}/text"] = rec["text"]
            out[f"{name}/{key}/num"] = rec["num"]
    return out


if __name__ == "__main__":
    PATH.parent.mkdir(exist_ok=True)
    arrays = record_all()
    np.savez_compressed(PATH, **arrays)
    print(f"wrote {PATH} ({PATH.stat().st_size} bytes, {len(arrays) // 2} streams)")
