"""Every consistent edit of a small fitted model: refused at load, or it steps.

The sweep behind ``tests/control/test_model_consistency.py`` (which runs a sample of it). A
controller is fitted as the tests' ``tiny_controller`` (1 subject, ``open_jar`` and
``drink_from_cup``, D = 1024, 168 kernels, trials 0 and 1) and saved. Then each edit in turn is
written with the state package's own writer (so the manifest is consistent) and loaded:

- every scalar field of ``meta.json``: +1, -1, x2, 0, -1, 1e300, a string, null (booleans:
  flipped, null, 0, a string; strings: another string, null, 0, the string with a suffix);
- every array: one row fewer, one more, flattened, transposed.

A model that loads steps through trial 2 of ``open_jar`` then trial 2 of ``drink_from_cup``
(``--frames`` of each, one clock). Any exception but ``ModelFormatError`` at load, or any
exception in ``step``, is a failure and listed.

Run::

    NUMBA_CACHE_DIR=.numba-cache nice -n 5 .venv/bin/python benchmarks/model_fuzz.py

It writes ``benchmarks/results/model_fuzz.json``; the last line is
``edits=... refused=... stepped=... unsavable=... raised=...``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from _provenance import commit, machine  # this directory
from shared_control import state
from shared_control.control import SharedController
from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.errors import ModelFormatError

OUT = Path(__file__).parent / "results" / "model_fuzz.json"
# the edits are the model tests' own (tests/control/model_edits.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "control"))
import model_edits  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=300, help="frames of each trial stepped")
    args = ap.parse_args()
    profile = default_profile()
    twin = generate(profile, n_subjects=1, n_trials=3, seed=0,
                    adls=["open_jar", "drink_from_cup"])
    ctrl = SharedController(profile, dim=1024, n_kernels=168, random_state=0).fit(
        twin.select(trials=[0, 1]))
    trials = [twin.select(trials=[2], adl=a).trials[0] for a in ("open_jar", "drink_from_cup")]
    frames = [(t.emg[f], t.acc[f], str(t.force_state[f])) for t in trials
              for f in range(min(args.frames, t.n_frames))]
    counts = {"refused": 0, "stepped": 0, "unsavable": 0, "raised": 0}
    failures = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        ctrl.save(Path(tmp) / "base")
        meta, arrays = state.load_state(Path(tmp) / "base", kind="SharedController")
        meta, arrays = json.loads(json.dumps(meta)), dict(arrays)
        edits = model_edits.edits(meta, arrays)
        for i, (kind, path, how) in enumerate(edits):
            m, a = model_edits.apply(meta, arrays, (kind, path, how))
            d = Path(tmp) / f"e{i}"
            try:
                state.save_state(d, m, a, kind="SharedController")
            except (ValueError, TypeError):
                counts["unsavable"] += 1
                continue
            where = "load"
            try:
                loaded = SharedController.load(d)
                where = "step"
                session = loaded.session()
                for f, (emg, acc, fs) in enumerate(frames):
                    session.step(emg, acc, fs, 0.05 * f)
                counts["stepped"] += 1
            except Exception as exc:  # the sweep's finding: listed, never hidden
                if where == "load" and isinstance(exc, ModelFormatError):
                    counts["refused"] += 1
                else:
                    counts["raised"] += 1
                    failures.append({"edit": [kind, "/".join(map(str, path)), repr(how)],
                                     "where": where,
                                     "error": f"{type(exc).__name__}: {exc}"[:300]})
            shutil.rmtree(d, ignore_errors=True)
    result = {"edits": len(edits), **counts, "frames_stepped": len(frames),
              "failures": failures, "seconds": round(time.perf_counter() - t0, 1),
              "commit": commit(), "machine": machine()}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1) + "\n")
    print(" ".join(f"{k}={result[k]}" for k in ("edits", "refused", "stepped", "unsavable",
                                                 "raised")))


if __name__ == "__main__":
    main()
