"""Which channel groups the sub-task classifier's ``features="auto"`` picks, and what each costs.

For every equal-length classification set aeon ships (train/test split as shipped) and for the
synthetic twin's accelerometer sub-task windows (seed 0, one classifier per ADL, trained on
trials 0-3 of each subject and tested on trial 4), fit ``SubtaskClassifier`` with
``features=("raw",)``, with ``("raw", "mstd", "jerk")`` and with ``"auto"``, and print the test
accuracy of each, the set ``auto`` chose, and the leave-one-out evidence it chose on: how many
more held-out training windows the richer set got right than raw, against one standard error
of that paired difference. Writes ``benchmarks/results/subtask_features.json``.

Last line: ``sets= auto_matches_best= auto_loss_pts_mean= rich_chosen=``.

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/subtask_features.py
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from _provenance import commit, machine
from shared_control.recognition import SubtaskClassifier

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "subtask_features.json"
AEON_SETS = ("BasicMotions", "GunPoint", "ArrowHead", "ItalyPowerDemand", "OSULeaf", "ACSF1")
RICH = ("raw", "mstd", "jerk")


def _aeon(name: str):
    from aeon.datasets import load_classification

    Xtr, ytr = load_classification(name, split="train")
    Xte, yte = load_classification(name, split="test")
    return np.asarray(Xtr, float), np.asarray(ytr).astype(str), np.asarray(Xte, float), \
        np.asarray(yte).astype(str)


def _twin_sets():
    from shared_control.data import default_profile
    from shared_control.data.synthetic import generate
    from shared_control.recognition import subtask_windows

    profile = default_profile()
    data = generate(profile, n_subjects=2, n_trials=5, seed=0)
    for subject in data.subjects:
        for adl in profile.adls:
            mine = data.select(subject=subject, adl=adl)

            def win(ts):
                parts = [subtask_windows(t, 100, mode="end") for t in ts]
                return (np.concatenate([p[0] for p in parts]),
                        np.concatenate([p[1] for p in parts]).astype(str))

            tr = [t for t in mine.trials if t.trial != 4]
            te = [t for t in mine.trials if t.trial == 4]
            yield f"twin/{subject}/{adl}", (*win(tr), *win(te))


def main() -> None:
    rows = []
    sets = [(n, lambda n=n: _aeon(n)) for n in AEON_SETS]
    sets += [(name, lambda d=d: d) for name, d in _twin_sets()]
    t0 = time.perf_counter()
    for name, load in sets:
        Xtr, ytr, Xte, yte = load()
        if Xtr.shape[-1] < 9 or len(np.unique(ytr)) < 2 or not set(yte) <= set(ytr):
            continue
        acc = {}
        for key, feats in (("raw", ("raw",)), ("rich", RICH), ("auto", "auto")):
            clf = SubtaskClassifier(n_kernels=2_000, features=feats, random_state=0)
            clf.fit(Xtr, ytr)
            acc[key] = float(np.mean(clf.predict(Xte) == yte))
            if key == "auto":
                chosen = "+".join(clf.features_)
                evidence = dict(clf.feature_test_)
        best = max(acc["raw"], acc["rich"])
        rows.append({"set": name, "n_train": len(ytr), "n_test": len(yte),
                     "channels": int(Xtr.shape[1]), "frames": int(Xtr.shape[2]),
                     "acc_raw": acc["raw"], "acc_rich": acc["rich"], "acc_auto": acc["auto"],
                     "auto_chose": chosen, "loo": evidence,
                     "auto_loss_pts": round(100 * (best - acc["auto"]), 2)})
        r = rows[-1]
        print(f"{name:28s} raw {r['acc_raw']:.4f} rich {r['acc_rich']:.4f} auto "
              f"{r['acc_auto']:.4f} ({chosen}; LOO rich-raw {evidence['gain']:+d} vs se "
              f"{evidence['se']:.1f})", flush=True)
    aeon_rows = [r for r in rows if not r["set"].startswith("twin/")]
    twin_rows = [r for r in rows if r["set"].startswith("twin/")]

    def summary(rs):
        return {"n": len(rs),
                "auto_matches_best": sum(r["auto_loss_pts"] <= 0 for r in rs),
                "auto_loss_pts_mean": round(float(np.mean([r["auto_loss_pts"] for r in rs])), 3)
                if rs else None,
                "rich_chosen": sum(r["auto_chose"] == "+".join(RICH) for r in rs)}

    record = {"script": "benchmarks/subtask_features.py", "commit": commit(),
              "machine": machine(),
              "seconds": round(time.perf_counter() - t0, 1), "n_kernels": 2_000,
              "aeon": summary(aeon_rows), "twin": summary(twin_rows), "rows": rows}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(record, indent=1) + "\n")
    s = summary(rows)
    print(f"wrote {OUT}")
    print(f"sets={s['n']} auto_matches_best={s['auto_matches_best']} "
          f"auto_loss_pts_mean={s['auto_loss_pts_mean']} rich_chosen={s['rich_chosen']}")


if __name__ == "__main__":
    main()
