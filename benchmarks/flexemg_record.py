"""The real-EMG figures of record: the flexemg protocol runs, kept in a results file.

Runs ``benchmarks/flexemg_protocol.py`` (seed 0, the default weighted encoder and the paper's
level encoder) for within-session, across-session and one-trial recalibration on subject 001
of ``../shared/data/flexemg`` and writes ``benchmarks/results/flexemg.json`` with each
command, its accuracy and time, the commit and the machine. Skips (exit 0, a message) when the
data is absent.

Last line: ``runs= within_s1= s1_to_s2= s1_to_s3= s1_to_s3_adapt1= within_s3=`` (weighted).

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/flexemg_record.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from _provenance import ROOT, commit, machine

DATA = ROOT.parent / "shared" / "data" / "flexemg"
OUT = ROOT / "benchmarks" / "results" / "flexemg.json"
RUNS = {
    "within_s1": ("001-Session1Train", "001-Session1Test", ()),
    "s1_to_s2": ("001-Session1Train", "001-Session2Test", ()),
    "s1_to_s3": ("001-Session1Train", "001-Session3Test", ()),
    "s1_to_s3_adapt1": ("001-Session1Train", "001-Session3Test",
                        ("--adapt", "001-Session3Train", "--adapt-trials", "1")),
    "within_s3": ("001-Session3Train", "001-Session3Test", ()),
}


def main() -> None:
    if not DATA.is_dir():
        print(f"no flexemg data at {DATA}: nothing run")
        return
    rows = []
    for encoder in ("weighted", "level"):
        for name, (train, test, extra) in RUNS.items():
            extra = tuple(str(DATA / x) if x.startswith("001-") else x for x in extra)
            cmd = [sys.executable, str(ROOT / "benchmarks" / "flexemg_protocol.py"),
                   "--train", str(DATA / train), "--test", str(DATA / test), "--seed", "0",
                   "--encoder", encoder, *extra]
            t0 = time.perf_counter()
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            last = out.strip().splitlines()[-1]
            acc = float(last.split("accuracy=")[1])
            rows.append({"run": name, "encoder": encoder, "accuracy": acc,
                         "seconds": round(time.perf_counter() - t0, 1),
                         "command": " ".join(["benchmarks/flexemg_protocol.py", "--train",
                                              train, "--test", test, "--seed", "0",
                                              "--encoder", encoder,
                                              *(Path(x).name for x in extra)])})
            print(f"{encoder:8s} {name:16s} accuracy={acc:.4f}", flush=True)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"script": "benchmarks/flexemg_record.py", "commit": commit(),
                               "machine": machine(), "data": "../shared/data/flexemg",
                               "rows": rows}, indent=1) + "\n")
    w = {r["run"]: r["accuracy"] for r in rows if r["encoder"] == "weighted"}
    print(f"wrote {OUT}")
    print(f"runs={len(rows)} " + " ".join(f"{k}={v:.4f}" for k, v in w.items()))


if __name__ == "__main__":
    main()
