"""Choose the ``device`` preset's ``refill_frames``: the accuracy it costs, the frame it saves.

After a change of ADL, the new ADL's sub-task classifier needs its streams refilled from the
window. With ``refill_frames = 0`` its first query comes at the next classification, and the
C library counts the whole window between the frame of the change and that query: the
heaviest frame of a stream. ``refill_frames = R`` delays that first query by R frames (in
Python and in C alike); the library spreads the refill over the light frames in between.

For each R, on the tuning seed 0 of the synthetic twin with the preset's fit
(``benchmarks/results/device_preset.json``: dimension, kernels, electrodes, accelerometer
features):

- per-frame actuation accuracy of the held-out trial 4 of every ADL of each of the 4
  subjects, fitted on trials 0-3 (``experiments.metrics.stream_folds``, the preset's
  protocol; R only changes the stream, so one fit per subject serves every R), from a reset
  before each trial, and with the same trials back to back in one session (where the ADL
  changes mid-window, as it does when R matters);
- the heaviest frame on the Cortex-M4 (QEMU ``mps2-an386``, ``-icount shift=0``, ``-O2``) of
  each subject's controller over the first ``--frames`` frames of its own held-out trials
  back to back (``benchmarks/device.py``'s stream), and the heaviest within 15 frames of a
  change of ADL; the figure of R is the heaviest over the subjects.

The rule: the smallest R whose heaviest frame is within 5 % of the least heaviest frame of
the candidates (the refill no longer decides it), among those that cost at most
``MAX_LOSS`` (0.5 points) of accuracy against R = 0, from resets and back to back. Run::

    NUMBA_CACHE_DIR=.numba-cache nice -n 10 .venv/bin/python benchmarks/device_refill.py \\
        --results benchmarks/results/device_refill.json

The last line is ``refill_frames= acc_r0= acc= acc_back_to_back_r0= acc_back_to_back=
insns_r0= insns=``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from _provenance import ROOT, commit, machine
from device import run_on_qemu
from shared_control import device as cross
from shared_control.control import SharedController, replay
from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments.metrics import (
    DecisionStream,
    TrialTruth,
    evaluate,
    stream_folds,
    summarize,
)

PRESET_RESULTS = ROOT / "benchmarks" / "results" / "device_preset.json"
CANDIDATES = (0, 3, 6, 9, 12)
#: Accuracy a refill delay may cost against none (per-frame, held-out twin trials).
MAX_LOSS = 0.005
#: A heaviest frame within this share of the least one is as good as the least.
NEAR = 0.05


def _with_refill(ctrl, r: int):
    params = ctrl.get_params(deep=False)
    params.pop("profile")
    return SharedController.from_layers(ctrl.profile, ctrl.layers_,
                                        **(params | {"refill_frames": r}))


def _replays(ctrl, test, subject) -> dict:
    out, joined = {}, {}
    for r in CANDIDATES:
        c = _with_refill(ctrl, r)
        out[r] = [evaluate(DecisionStream.from_decisions(replay(c, t)),
                           TrialTruth.from_trial(t), ctrl.profile) for t in test.trials]
        # the same trials back to back in one session, no reset: a change of ADL mid-window
        session = c.session()
        joined[r] = [evaluate(DecisionStream.from_decisions(replay(session, t, reset=False)),
                              TrialTruth.from_trial(t), ctrl.profile) for t in test.trials]
    return {"metrics": out, "back_to_back": joined, "controller": ctrl}


def _qemu(ctrl, test, frames: int, tmp: Path, timeout: float) -> dict:
    out = {}
    for r in CANDIDATES:
        run = run_on_qemu(_with_refill(ctrl, r), test.trials, frames, tmp / f"r{r}", timeout)
        insns = run.step_insns()
        adl = run.decisions[:, 1]
        change = np.flatnonzero((adl[1:] != adl[:-1]) & (adl[1:] >= 0)) + 1
        near = np.zeros(len(adl), dtype=bool)
        for t in change:
            near[t: t + 15] = True
        out[r] = {"frames": len(insns), "heaviest": int(insns.max()),
                  "heaviest_near_a_change": int(insns[near].max()) if near.any() else None,
                  "changes": len(change), "median": int(np.median(insns))}
        print(f"refill_frames={r}: {out[r]}", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, help="write the JSON results here")
    ap.add_argument("--frames", type=int, default=600,
                    help="frames of each held-out trial run on QEMU")
    ap.add_argument("--subjects", type=int, default=4, help="twin subjects")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--qemu-timeout", type=float, default=900.0)
    args = ap.parse_args(argv)
    why = cross.cross_tools()
    if why is not None:
        print(f"Cortex-M4 tools: {why}")
        return 2
    preset = json.loads(PRESET_RESULTS.read_text())["preset"]
    profile = default_profile()
    data = generate(profile, n_subjects=args.subjects, n_trials=5, seed=0)
    step = int(preset.get("channel_step", 1))
    if step > 1:
        data = data.select_channels(range(0, data.trials[0].emg.shape[1], step))
    params = {"dim": preset["dim"], "n_kernels": preset["n_kernels"],
              "acc_features": preset.get("acc_features", "auto"), "random_state": 0}
    parts = stream_folds(data, profile, folds="last", n_jobs=args.n_jobs, on_fold=_replays,
                         controller_params=params)
    acc = {r: summarize([m for p in parts for m in p["extra"]["metrics"][r]])["accuracy"]
           for r in CANDIDATES}
    joined = {r: summarize([m for p in parts for m in p["extra"]["back_to_back"][r]])[
        "accuracy"] for r in CANDIDATES}
    by_subject = {}
    with tempfile.TemporaryDirectory() as tmp:
        for p in parts:
            s = p["subject"]
            print(f"subject {s}:", flush=True)
            by_subject[s] = _qemu(p["extra"]["controller"], data.select(subject=s, trials=[4]),
                                  args.frames, Path(tmp) / s, args.qemu_timeout)
    # the heaviest frame of every subject's fit
    insns = {r: {"heaviest": max(v[r]["heaviest"] for v in by_subject.values()),
                 "heaviest_near_a_change": max(v[r]["heaviest_near_a_change"] or 0
                                               for v in by_subject.values()),
                 "by_subject": {s: v[r] for s, v in by_subject.items()}} for r in CANDIDATES}
    least = min(v["heaviest"] for v in insns.values())
    ok = [r for r in CANDIDATES if acc[r] >= acc[0] - MAX_LOSS
          and joined[r] >= joined[0] - MAX_LOSS and insns[r]["heaviest"] <= (1 + NEAR) * least]
    best = min(ok) if ok else 0
    rows = [{"refill_frames": r, "accuracy": acc[r], "accuracy_back_to_back": joined[r],
             "per_subject": {p["subject"]: summarize(p["extra"]["metrics"][r])["accuracy"]
                             for p in parts}, "cortex_m4_O2": insns[r]} for r in CANDIDATES]
    result = {"script": "benchmarks/device_refill.py", "argv": sys.argv[1:], "commit": commit(),
              "machine": machine(), "preset": preset, "seed": 0, "subjects": args.subjects,
              "rows": rows, "refill_frames": best}
    if args.results:
        args.results.write_text(json.dumps(result, indent=1) + "\n")
    print(f"refill_frames={best} acc_r0={acc[0]:.4f} acc={acc[best]:.4f} "
          f"acc_back_to_back_r0={joined[0]:.4f} acc_back_to_back={joined[best]:.4f} "
          f"insns_r0={insns[0]['heaviest']} insns={insns[best]['heaviest']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
