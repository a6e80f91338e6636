"""Calibration of the synthetic twin: accuracies of quick proxies of the paper's baselines.

Prints, for a dataset from ``shared_control.data.synthetic.generate``:

- ADL from EMG (paper: 92.5 %): 5 s windows (100 frames) shifted by 2 s (40 frames), the mean MAV
  of each channel (log) as features, nearest-centroid and logistic-regression classifiers,
  leave-one-trial-out within each subject.
- sub-task from accelerometer (paper: 91.7 %): one window per segment resampled to 100 frames,
  channels = 3 axes + moving standard deviation over 10 frames + jerk, MiniRocket (aeon) +
  RidgeClassifierCV, one classifier per (subject, ADL) (the paper classifies given the ADL),
  leave-one-trial-out.
- EMG last-repetition indicator: segments inside loops, log mean MAV per channel over the second
  half of the segment, logistic regression per (subject, ADL), leave-one-trial-out, balanced
  accuracy (chance 50 %).
- with ``--real``, the project's own ``HDCClassifier`` / ``SubtaskClassifier`` when they exist.

Usage::

    python benchmarks/calibrate_synthetic.py                 # default dataset, difficulty 1
    python benchmarks/calibrate_synthetic.py --difficulty 0.5 --subjects 2
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from sklearn.linear_model import LogisticRegression, RidgeClassifierCV
from sklearn.preprocessing import StandardScaler

from shared_control.data import default_profile
from shared_control.data.synthetic import generate


def emg_windows(trial, length=100, step=40):
    n = trial.n_frames
    starts = range(0, max(n - length, 0) + 1, step)
    return np.stack([trial.emg[s : s + length] for s in starts])  # (w, length, C)


def adl_accuracy(ds):
    out = {}
    for subject in ds.subjects:
        sub = ds.select(subject=subject)
        trials = sorted({t.trial for t in sub})
        acc_nc, acc_lr = [], []
        for k in trials:
            xtr, ytr, xte, yte = [], [], [], []
            for t in sub:
                f = np.log(emg_windows(t).mean(axis=1))
                (xte if t.trial == k else xtr).append(f)
                (yte if t.trial == k else ytr).extend([t.adl] * len(f))
            xtr, xte = np.concatenate(xtr), np.concatenate(xte)
            ytr, yte = np.array(ytr), np.array(yte)
            sc = StandardScaler().fit(xtr)
            a, b = sc.transform(xtr), sc.transform(xte)
            classes = np.unique(ytr)
            cent = np.stack([a[ytr == c].mean(axis=0) for c in classes])
            pred = classes[np.argmin(((b[:, None, :] - cent[None]) ** 2).sum(-1), axis=1)]
            acc_nc.append(np.mean(pred == yte))
            lr = LogisticRegression(C=0.1, max_iter=2000).fit(a, ytr)
            acc_lr.append(np.mean(lr.predict(b) == yte))
        out[subject] = (float(np.mean(acc_nc)), float(np.mean(acc_lr)))
    return out


def acc_features(trial, length=100):
    """One (9, length) series per segment: axes, moving std over 10 frames, jerk."""
    xs, ys, trs = [], [], []
    for seg in trial.segments():
        a = trial.acc[seg.start : seg.stop]
        src = np.linspace(0, len(a) - 1, length)
        a = np.stack([np.interp(src, np.arange(len(a)), a[:, k]) for k in range(3)], axis=1)
        pad = np.pad(a, ((9, 0), (0, 0)), mode="edge")
        win = np.lib.stride_tricks.sliding_window_view(pad, 10, axis=0)
        mstd = win.std(axis=-1)
        jerk = np.diff(a, axis=0, prepend=a[:1])
        xs.append(np.concatenate([a, mstd, jerk], axis=1).T)
        ys.append(seg.label)
        trs.append(trial.trial)
    return xs, ys, trs


def subtask_accuracy(ds, n_kernels=2000):
    from aeon.transformations.collection.convolution_based import MiniRocket

    out = {}
    for subject in ds.subjects:
        per_adl = {}
        for adl in ds.adls:
            xs, ys, trs = [], [], []
            for t in ds.select(subject=subject, adl=adl):
                a, b, c = acc_features(t)
                xs += a
                ys += b
                trs += c
            x, y, tr = np.stack(xs), np.array(ys), np.array(trs)
            correct = total = 0
            for k in np.unique(tr):
                te = tr == k
                mr = MiniRocket(n_kernels=n_kernels, random_state=0)
                ftr = mr.fit_transform(x[~te])
                fte = mr.transform(x[te])
                sc = StandardScaler().fit(ftr)
                clf = RidgeClassifierCV(alphas=np.logspace(-3, 3, 10))
                clf.fit(sc.transform(ftr), y[~te])
                correct += int((clf.predict(sc.transform(fte)) == y[te]).sum())
                total += int(te.sum())
            per_adl[adl] = correct / total
        out[subject] = per_adl
    return out


def indicator_accuracy(ds):
    out = {}
    for subject in ds.subjects:
        scores = []
        for adl in ds.adls:
            if not ds.profile.loops(adl):
                continue
            looped = set()
            for lp in ds.profile.loops(adl):
                names = ds.profile.subtasks(adl)
                looped |= set(names[names.index(lp.first) : names.index(lp.last) + 1])
            x, y, tr, lab = [], [], [], []
            for t in ds.select(subject=subject, adl=adl):
                for seg in t.segments():
                    if seg.label not in looped:
                        continue
                    half = (seg.start + seg.stop) // 2
                    x.append(np.log(t.emg[half : seg.stop].mean(axis=0)))
                    y.append(int(seg.last_rep))
                    tr.append(t.trial)
                    lab.append(seg.label)
            x, y, tr = np.array(x), np.array(y), np.array(tr)
            for k in np.unique(tr):
                te = tr == k
                sc = StandardScaler().fit(x[~te])
                clf = LogisticRegression(C=0.05, max_iter=2000, class_weight="balanced")
                clf.fit(sc.transform(x[~te]), y[~te])
                p = clf.predict(sc.transform(x[te]))
                yt = y[te]
                rec = [np.mean(p[yt == c] == c) for c in (0, 1) if (yt == c).any()]
                scores.append(float(np.mean(rec)))
        out[subject] = float(np.mean(scores))
    return out


def real_accuracy(ds, dim=4096, n_kernels=2000, subtask=True):
    """The project's own recognisers (if present), leave-one-trial-out within each subject."""
    from shared_control.recognition import ADLRecognizer, SubtaskClassifier, subtask_windows

    res = {}
    for subject in ds.subjects:
        sub = ds.select(subject=subject)
        hits = total = 0
        ind_scores, st_hits, st_total = [], 0, 0
        for k in sorted({t.trial for t in sub}):
            rec = ADLRecognizer(dim=dim, random_state=0).fit(sub.exclude(trials=k))
            for t in sub.select(trials=k):
                pred, _ = rec.predict_trial(t)
                hits += int((pred == t.adl).sum())
                total += len(pred)
                x, y, *rest = rec.indicator_windows(t)
                if len(y) and y.any() and (~y).any():
                    extra = {"subtask": rest[0]} if rest else {}
                    p = rec.predict_last_rep_proba(x, adl=t.adl, **extra) > 0.5
                    ind_scores.append(0.5 * (np.mean(p[y]) + np.mean(~p[~y])))
        if subtask:
            for adl in ds.adls:
                one = sub.select(adl=adl)
                for k in sorted({t.trial for t in one}):
                    xs, ys = zip(*(subtask_windows(t) for t in one.exclude(trials=k)), strict=True)
                    clf = SubtaskClassifier(n_kernels=n_kernels, random_state=0)
                    clf.fit(np.concatenate(xs), np.concatenate(ys))
                    for t in one.select(trials=k):
                        x, y = subtask_windows(t)
                        st_hits += int((clf.predict(x) == y).sum())
                        st_total += len(y)
        res[subject] = (hits / total, float(np.mean(ind_scores)) if ind_scores else float("nan"),
                        st_hits / st_total if st_total else float("nan"))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--difficulty", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--subjects", type=int, default=4)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--kernels", type=int, default=2000)
    ap.add_argument("--skip-subtask", action="store_true", help="skip the (slower) MiniRocket")
    ap.add_argument("--real", action="store_true",
                    help="also evaluate shared_control.recognition's ADLRecognizer and "
                         "SubtaskClassifier")
    ap.add_argument("--dim", type=int, default=4096, help="HDC dimension for --real")
    ap.add_argument("--proxies", action=argparse.BooleanOptionalAction, default=True)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")

    t0 = time.perf_counter()
    ds = generate(default_profile(), n_subjects=args.subjects, n_trials=args.trials,
                  seed=args.seed, difficulty=args.difficulty)
    gen_s = time.perf_counter() - t0
    n_frames = sum(t.n_frames for t in ds)
    print(f"generated {len(ds)} trials, {n_frames} frames in {gen_s:.2f} s "
          f"(difficulty {args.difficulty}, seed {args.seed})")

    if args.real:
        t0 = time.perf_counter()
        res = real_accuracy(ds, dim=args.dim, n_kernels=args.kernels,
                            subtask=not args.skip_subtask)
        print(f"project recognisers, LOTO within subject (D={args.dim}, "
              f"{time.perf_counter() - t0:.0f} s): ADL (HDC) / last-rep indicator (balanced) / "
              "sub-task (SubtaskClassifier)")
        for s, (a, b, c) in res.items():
            print(f"  {s:4s} {100 * a:6.1f} %  {100 * b:6.1f} %  {100 * c:6.1f} %")
        means = np.nanmean(np.array(list(res.values())), axis=0)
        print(f"  mean {100 * means[0]:6.1f} %  {100 * means[1]:6.1f} %  {100 * means[2]:6.1f} %")
    if not args.proxies:
        return

    adl = adl_accuracy(ds)
    print("ADL from EMG windows (LOTO)    nearest-centroid  logistic")
    for s, (a, b) in adl.items():
        print(f"  {s:4s}                           {100 * a:6.1f} %        {100 * b:6.1f} %")
    print(f"  mean                           {100 * np.mean([v[0] for v in adl.values()]):6.1f} %"
          f"        {100 * np.mean([v[1] for v in adl.values()]):6.1f} %   (paper 92.5 %)")

    ind = indicator_accuracy(ds)
    print("last-rep indicator from EMG (balanced accuracy, LOTO)")
    for s, a in ind.items():
        print(f"  {s:4s} {100 * a:6.1f} %")
    print(f"  mean {100 * np.mean(list(ind.values())):6.1f} %")

    if not args.skip_subtask:
        t0 = time.perf_counter()
        st = subtask_accuracy(ds, n_kernels=args.kernels)
        print(f"sub-task from accelerometer, MiniRocket({args.kernels}) + ridge, LOTO "
              f"({time.perf_counter() - t0:.0f} s)")
        adls = list(ds.adls)
        print("  " + " ".join(f"{a[:10]:>10s}" for a in adls) + "      mean")
        for s, per in st.items():
            vals = [per[a] for a in adls]
            print("  " + " ".join(f"{100 * v:9.1f}%" for v in vals)
                  + f"  {100 * np.mean(vals):7.1f}%  {s}")
        allv = [v for per in st.values() for v in per.values()]
        print(f"  mean over subjects and ADLs: {100 * np.mean(allv):.1f} %   (paper 91.7 %)")


if __name__ == "__main__":
    main()
