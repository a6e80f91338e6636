"""Time of the first ``step()`` after loading a saved controller, with and without warm-up.

``SharedController.load`` runs every numba kernel once (``warm_up``) so that the first frame of
a live stream is not the one that pays for compilation and caches. This script fits and saves a
controller once, then, each in a fresh Python process (nothing compiled in memory; the numba
disk cache as a deployed device would have it), loads it and times the first 20 steps:

- ``warm``: ``SharedController.load(dir)`` (the public path, with warm-up);
- ``cold``: the same state rebuilt without the warm-up (``FittedLayers.from_state`` and
  ``SharedController.from_layers``).

Run::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/first_step.py

The step that pays for compilation is not frame 0 (still warming up) but the first one that runs
each layer (the first ADL query after 1 s, the first sub-task classification after 5 s), so the
figure is the slowest of the first 160 steps. The last line is
``first_steps_max_ms=... cold_first_steps_max_ms=... median_step_ms=... load_s=...``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

_CHILD = r"""
import json, sys, time
import numpy as np
from shared_control import state
from shared_control.control import FittedLayers, SharedController
from shared_control.data import Dataset, Profile

directory, data_path, mode = sys.argv[1:4]
t0 = time.perf_counter()
if mode == "warm":
    ctrl = SharedController.load(directory)
else:
    meta, arrays = state.load_state(directory, kind="SharedController")
    profile = Profile.from_dict(meta["profile"])
    layers = FittedLayers.from_state(profile, meta["layers"], arrays)
    ctrl = SharedController.from_layers(profile, layers, dim=meta["params"]["dim"])
load_s = time.perf_counter() - t0
trial = Dataset.load(data_path).trials[0]
session = ctrl.session()
times = []
for f in range(160):
    t = time.perf_counter()
    session.step(trial.emg[f], trial.acc[f], str(trial.force_state[f]))
    times.append(1000.0 * (time.perf_counter() - t))
# the first frames that run each layer: the first ADL query (warm-up end) and the first
# sub-task classification (full window)
print(json.dumps({"load_s": load_s, "first_ms": times[0], "max_ms": max(times),
                  "median_ms": float(np.median(times))}))
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--n-kernels", type=int, default=10_000)
    args = ap.parse_args(argv)

    from shared_control.control import SharedController
    from shared_control.data import default_profile
    from shared_control.data.synthetic import generate

    profile = default_profile()
    data = generate(profile, n_subjects=1, n_trials=3, seed=0,
                    adls=["open_jar", "drink_from_cup"])
    with tempfile.TemporaryDirectory() as tmp:
        model, data_path = Path(tmp) / "model", Path(tmp) / "test.h5"
        SharedController(profile, dim=args.dim, n_kernels=args.n_kernels,
                         random_state=0).fit(data.select(trials=[0, 1])).save(model)
        data.select(trials=[2]).save(data_path)
        out = {}
        for mode in ("warm", "cold"):
            res = subprocess.run([sys.executable, "-c", _CHILD, str(model), str(data_path),
                                  mode], capture_output=True, text=True, check=True)
            out[mode] = json.loads(res.stdout.strip().splitlines()[-1])
            print(f"{mode}: load {out[mode]['load_s']:.2f} s, first step "
                  f"{out[mode]['first_ms']:.2f} ms, slowest of 160 {out[mode]['max_ms']:.2f} "
                  f"ms, median {out[mode]['median_ms']:.3f} ms")
    print(f"first_steps_max_ms={out['warm']['max_ms']:.2f} "
          f"cold_first_steps_max_ms={out['cold']['max_ms']:.2f} "
          f"median_step_ms={out['warm']['median_ms']:.3f} load_s={out['warm']['load_s']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
