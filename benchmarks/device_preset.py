"""Choose the ``device`` preset: the model sizes and accuracies of candidate fits.

For every candidate ``(dim, n_kernels, channel_step, acc_features)`` (and the full model,
D = 10,000 with 10,000 MiniRocket kernels, every electrode and ``acc_features="auto"``), fits
one controller per synthetic twin subject on its trials 0-3 and replays its held-out trial 4
of every ADL (``experiments.metrics.stream_folds``, the project's per-frame actuation
accuracy), with the EMG of every ``channel_step``-th electrode from the first
(``Dataset.select_channels``: a device that reads fewer electrodes); exports each fitted
controller (``shared_control.device``) to measure its constant tables (flash) and
``sizeof(sc_state)`` (RAM); and runs the flexemg within-session protocol
(``benchmarks/flexemg_protocol.py``, EMG only) at the candidate's dimension and electrodes.
The preset is, among the candidates that fit the budget of an STM32F4-class part (1 MB of
tables, 192 KB of state) and lose at most 2 points against the full model on the twin and on
flexemg, the one with the least work per frame: first the fewest accelerometer channels in
its heaviest MiniRocket classifier (the heaviest frame on the device is a classification
over the whole window, whose work grows with those channels: 3 raw axes, or 9 with the
moving std and jerk), then the least encoding work (electrodes x dimension: the spatial
encoder runs on every frame), then the smallest tables (fewest kernels); when none is within
2 points, the most accurate one on the twin that fits. Run::

    NUMBA_CACHE_DIR=.numba-cache nice -n 10 .venv/bin/python benchmarks/device_preset.py \\
        --results benchmarks/results/device_preset.json

The last line is ``preset_dim= preset_n_kernels= preset_channel_step= preset_acc_features=
acc_full= acc_device= table_kb= state_kb=``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _provenance import ROOT, commit, machine
from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.device import DEVICE_BUDGET, export_controller
from shared_control.experiments.metrics import stream_folds, summarize

FULL = (10_000, 10_000, 1, "auto")
#: (dim, n_kernels, channel_step, acc_features): every channel_step-th electrode from the
#: first; acc_features as SharedController's ("auto", or "raw": the three axes alone)
CANDIDATES = ((2048, 420, 1, "auto"), (2048, 840, 1, "auto"), (4096, 840, 1, "auto"),
              (4096, 1680, 1, "auto"), (8192, 420, 1, "auto"), (8192, 840, 1, "auto"),
              (8192, 1260, 1, "auto"), (8192, 420, 2, "auto"), (8192, 420, 3, "auto"),
              (8192, 420, 4, "auto"), (8192, 420, 1, "raw"), (8192, 420, 2, "raw"),
              (8192, 420, 3, "raw"), (8192, 420, 4, "raw"))
#: Largest drop of the twin accuracy below the full model's that the preset may cost.
MAX_DROP = 0.02
FLEXEMG = ROOT.parent / "shared" / "data" / "flexemg"


def _sizes(ctrl, test, subject) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        r = export_controller(ctrl, Path(tmp) / "c")
    layers = ctrl.layers_
    models = [m for a in layers.per_adl.values() for m in (a.subtask, a.recent)
              if m is not None] + [m for m in (layers.acc_adl_model,) if m is not None]
    return {"table_bytes": r.table_bytes, "state_bytes": r.state_bytes,
            "n_features": r.n_features,
            "acc_channels": max(3 * len(m.features) for m in models)}


def _flexemg(dim: int, channel_step: int) -> float | None:
    if not (FLEXEMG / "001-Session1Train").is_dir():
        return None
    cmd = [sys.executable, str(ROOT / "benchmarks" / "flexemg_protocol.py"), "--train",
           str(FLEXEMG / "001-Session1Train"), "--test", str(FLEXEMG / "001-Session1Test"),
           "--dim", str(dim), "--seed", "0", "--channel-step", str(channel_step)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return float(out.strip().splitlines()[-1].split("=")[1])


def measure(dim: int, n_kernels: int, channel_step: int, acc_features: str, data, profile,
            n_jobs: int) -> dict:
    """Twin accuracy, sizes and flexemg accuracy of one candidate."""
    t0 = time.perf_counter()
    n_ch = data.trials[0].emg.shape[1]
    if channel_step > 1:
        data = data.select_channels(range(0, n_ch, channel_step))
    parts = stream_folds(data, profile, folds="last", n_jobs=n_jobs, on_fold=_sizes,
                         controller_params={"dim": dim, "n_kernels": n_kernels,
                                            "acc_features": acc_features, "random_state": 0})
    metrics = [m for p in parts for m in p["metrics"]]
    sizes = [p["extra"] for p in parts]
    row = {"dim": dim, "n_kernels": n_kernels, "channel_step": channel_step,
           "acc_features": acc_features, "n_channels": len(range(0, n_ch, channel_step)),
           "accuracy": summarize(metrics)["accuracy"],
           "per_subject": {p["subject"]: summarize(p["metrics"])["accuracy"] for p in parts},
           "table_bytes": max(s["table_bytes"] for s in sizes),
           "state_bytes": max(s["state_bytes"] for s in sizes),
           "n_features": max(s["n_features"] for s in sizes),
           "acc_channels": max(s["acc_channels"] for s in sizes),
           "flexemg_accuracy": _flexemg(dim, channel_step), "seconds": time.perf_counter() - t0}
    row["fits"] = (row["table_bytes"] <= DEVICE_BUDGET["flash_bytes"]
                   and row["state_bytes"] <= DEVICE_BUDGET["ram_bytes"])
    print(f"dim={dim:6d} n_kernels={n_kernels:6d} channels={row['n_channels']:3d} "
          f"acc_features={acc_features} acc_channels={row['acc_channels']} "
          f"acc={row['accuracy']:.4f} "
          f"tables={row['table_bytes'] / 1024:8.1f} KB state={row['state_bytes'] / 1024:6.1f} KB "
          f"flexemg={row['flexemg_accuracy']} fits={row['fits']} ({row['seconds']:.0f} s)",
          flush=True)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, help="write the JSON results here")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--subjects", type=int, default=4, help="twin subjects")
    args = ap.parse_args(argv)
    profile = default_profile()
    data = generate(profile, n_subjects=args.subjects, n_trials=5, seed=0)
    rows = [measure(*c, data, profile, args.n_jobs) for c in (FULL, *CANDIDATES)]
    full, cands = rows[0], [r for r in rows[1:] if r["fits"]]
    if not cands:
        print("no candidate fits the budget")
        return 1

    def close_to_full(r: dict) -> bool:
        if r["accuracy"] < full["accuracy"] - MAX_DROP:
            return False
        fa, ff = r["flexemg_accuracy"], full["flexemg_accuracy"]
        return fa is None or ff is None or fa >= ff - MAX_DROP

    close = [r for r in cands if close_to_full(r)]
    if close:
        best = min(close, key=lambda r: (r["acc_channels"], r["n_channels"] * r["dim"],
                                         r["table_bytes"], -r["accuracy"]))
    else:
        best = max(cands, key=lambda r: (r["accuracy"], -r["table_bytes"]))
    result = {"script": "benchmarks/device_preset.py", "argv": sys.argv[1:], "commit": commit(),
              "machine": machine(), "budget": DEVICE_BUDGET, "subjects": args.subjects,
              "rows": rows, "preset": {"dim": best["dim"], "n_kernels": best["n_kernels"],
                                       "channel_step": best["channel_step"],
                                       "acc_features": best["acc_features"]}}
    if args.results:
        args.results.write_text(json.dumps(result, indent=1) + "\n")
    print(f"preset_dim={best['dim']} preset_n_kernels={best['n_kernels']} "
          f"preset_channel_step={best['channel_step']} "
          f"preset_acc_features={best['acc_features']} "
          f"acc_full={full['accuracy']:.4f} acc_device={best['accuracy']:.4f} "
          f"table_kb={best['table_bytes'] / 1024:.1f} state_kb={best['state_bytes'] / 1024:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
