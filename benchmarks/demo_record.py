"""Run the main job as a user does and keep its figures in a committed results file.

Runs ``shared-control demo --out DIR --n-jobs 2 --force`` (``--full`` with ``--full``) in a
subprocess, timed from outside, then writes ``benchmarks/results/demo_quick.json`` (or
``demo_full.json``): the command, the commit, the machine, the wall time, the stage times and
the report's headline rows (each figure beside the paper's and the chance level), which the
docs quote. The report itself stays in the temporary folder (``--keep DIR`` keeps it).

Last line: ``wall_s= stages_s= streaming_held_out= closed_loop= rows=``.

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/demo_record.py [--full]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

from _provenance import commit, machine

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the demo with --full")
    ap.add_argument("--keep", type=Path, help="keep the report in this folder")
    args = ap.parse_args()
    exe = Path(sys.executable).with_name("shared-control")
    out = Path(tempfile.mkdtemp(prefix="demo-record-")) / "report"
    cmd = [str(exe), "demo", "--out", str(out), "--n-jobs", "2", "--force"]
    if args.full:
        cmd.append("--full")
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=os.environ | {"MPLBACKEND": "Agg"})
    wall = time.perf_counter() - t0
    metrics = json.loads((out / "metrics.json").read_text())

    sys.path.insert(0, str(ROOT / "src"))
    from shared_control.experiments import summary

    rows = summary.headline_rows(metrics)
    record = {
        "command": "shared-control demo --out DIR --n-jobs 2 --force"
                   + (" --full" if args.full else ""),
        "script": "benchmarks/demo_record.py" + (" --full" if args.full else ""),
        "commit": commit(),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "wall_s": round(wall, 1),
        "timings_s": metrics.get("timings_s", {}),
        "config": metrics.get("config", {}),
        "headline_columns": ["layer", "quantity", "paper", "chance", "measured"],
        "headline_rows": rows,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / ("demo_full.json" if args.full else "demo_quick.json")
    path.write_text(json.dumps(record, indent=1) + "\n")
    if args.keep:
        shutil.copytree(out, args.keep, dirs_exist_ok=True)
    shutil.rmtree(out.parent, ignore_errors=True)
    stream = metrics.get("streaming", {}).get("report", {}) or {}
    loop = metrics.get("closed_loop", {}).get("success_rate", {}) or {}
    print(f"wrote {path}")
    print(f"wall_s={wall:.0f} stages_s={metrics.get('timings_s', {}).get('total', 0):.0f} "
          f"streaming_held_out={stream.get('accuracy', float('nan')):.4f} "
          f"closed_loop={loop.get('controller', float('nan'))} rows={len(rows)}")


if __name__ == "__main__":
    main()
