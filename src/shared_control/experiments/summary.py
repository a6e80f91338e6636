"""Headline numbers of every evaluation beside the paper's, for the report and the console.

Every number here is read from the metrics dict the experiments returned; nothing is recomputed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from shared_control.experiments.report import Section

__all__ = ["headline_rows", "print_table", "sections"]


def _pct(x: float | None, digits: int = 1) -> str:
    return "n/a" if x is None else f"{100 * x:.{digits}f}%"


def _pts(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:+.1f} pts"


def _neg(x: float | None) -> float | None:
    return None if x is None else -x


def _get(d: dict, *keys, default=None):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def headline_rows(metrics: dict[str, Any]) -> list[list[str]]:
    """Rows ``[figure, quantity, paper, measured]`` of the summary table."""
    rows: list[list[str]] = []
    m = metrics.get("fig3a_adl")
    if m and "skipped" not in m:
        rows.append(["Fig. 3a", "ADL from EMG (HDC), leave-one-trial-out (lowest subject)",
                     "92.5% (> 91%)",
                     f"{_pct(m['mean_accuracy'])} ({_pct(m['min_subject_accuracy'])})"])
        if m.get("indicator_balanced_accuracy") is not None:
            rows.append(["Fig. 3a", "  EMG last-repetition indicator (balanced accuracy)", "-",
                         _pct(m["indicator_balanced_accuracy"])])
    m = metrics.get("fig3b_subtask")
    if m and "skipped" not in m:
        rows.append(["Fig. 3b", "sub-task from accelerometer (ROCKET), given the ADL", "91.7%",
                     _pct(m["mean_accuracy"])])
    m = metrics.get("fig4a_intent")
    if m and "skipped" not in m:
        pm = m["per_model"]
        rows.append(["Fig. 4a", "next sub-task, ideal input (DBN, true indicator)", "92%",
                     _pct(pm["dbn"]["mean"])])
        rows.append(["Fig. 4a", "  baseline: Markov chain (no indicator)", "-",
                     _pct(pm["markov"]["mean"])])
        if "dbn_noisy" in pm:
            rows.append(["Fig. 4a", "  DBN, indicator flipped 10% (EMG-indicator stand-in)", "-",
                         _pct(pm["dbn_noisy"]["mean"])])
    m = metrics.get("fig4b_integration")
    if m and "skipped" not in m:
        rows += _integration_rows(m)
    m = metrics.get("fig5_capacity")
    if m and "skipped" not in m:
        rows += _capacity_rows(m)
    m = metrics.get("closed_loop")
    if m and "skipped" not in m:
        rows += _closed_loop_rows(m)
    return rows


def _integration_rows(m: dict) -> list[list[str]]:
    ideal = _get(m, "ideal", "mean")
    emg = _get(m, "ideal_emg_indicator", "mean")
    raw = _get(m, "integrated", "mean")
    corr = _get(m, "corrected", "mean")
    rows = [
        ["Fig. 4b", "next sub-task, ideal input (true sub-task and indicator)", "92%",
         _pct(ideal)],
        ["Fig. 4b", "  true sub-task, EMG indicator (the paper's Fig. 4a input)", "92%",
         _pct(emg)],
        ["Fig. 4b", "next sub-task, integrated (layer 1 -> layer 2), loss vs ideal",
         "about -10 pts", f"{_pct(raw)} ({_pts(_neg(_get(m, 'loss', 'integrated')))})"],
        ["beyond", "integrated with error correction (forward filtering), loss vs ideal",
         "target: >= -3 pts", f"{_pct(corr)} ({_pts(_neg(_get(m, 'loss', 'corrected')))})"],
    ]
    fo = _get(m, "corrected_first_order", "mean")
    if fo is not None:
        rows.append(["beyond", "  the same, first-order filter only (no habit context)",
                     "target: >= -3 pts",
                     f"{_pct(fo)} ({_pts(_neg(_get(m, 'loss', 'corrected_first_order')))})"])
    so = _get(m, "ideal_second_order", "mean")
    if so is not None:
        rows.append(["beyond", "  corrected vs the same second-order model with ideal input",
                     "target: >= -3 pts",
                     f"{_pct(so)} ideal ("
                     f"{_pts(_neg(_get(m, 'loss', 'corrected_vs_second_order_ideal')))})"])
    act = _get(m, "actuation", "oracle_segmentation", "corrected", "mean")
    if act is not None:
        rows.append(["beyond", "actuation accuracy per frame, segment ends known (corrected)",
                     "-", _pct(act)])
    stream = _get(m, "actuation", "streaming", "corrected", "accuracy")
    if stream is not None:
        subj = _get(m, "actuation", "streaming", "subject")
        rows.append(["beyond", f"actuation accuracy per frame, streaming controller ({subj})",
                     "-", _pct(stream)])
    return rows


def _capacity_rows(m: dict) -> list[list[str]]:
    dims = m["dims"]
    k = dims.index(10_000) if 10_000 in dims else len(dims) - 1
    d = f"D={dims[k]:,}"
    rows = []
    tp = m["variants"].get("two_pv")
    if tp:
        pv = [tp["per_pv"][name]["mean"][k] for name in tp["pv_names"]]
        rows.append(["Fig. 5", f"recall, two PVs, {d} (overall / PV1 / PV2)",
                     "98.4% / 97.9% / 100% (D=10,000)",
                     f"{_pct(tp['mean'][k])} / {_pct(pv[0])} / {_pct(pv[1])}"])
    for v in ("pruned", "naive"):
        if v in m["variants"]:
            rows.append(["Fig. 5", f"recall, {v}, {d}", "below two PVs",
                         _pct(m["variants"][v]["mean"][k])])
    reach = _get(m, "summary", "min_dim_reaching_target") or {}
    for v in ("two_pv", "per_adl", "corrected"):
        if v in reach:
            rows.append(["Fig. 5" if v == "two_pv" else "beyond",
                         f"smallest swept D with mean recall >= 98.4%, {v}", "-",
                         "none swept" if reach[v] is None else f"D={reach[v]:,}"])
    return rows


def _closed_loop_rows(m: dict) -> list[list[str]]:
    per = m.get("per_adl") or {}
    rows = []
    for who, label in (("oracle_success", "true actuations (oracle)"),
                       ("controller_success", "fitted controller, recorded EMG/acc")):
        vals = [bool(v[who]) for v in per.values() if v.get(who) is not None]
        if vals:
            rows.append(["sim", f"closed loop, object lifted and held: {label}", "-",
                         f"{sum(vals)}/{len(vals)} ADLs"])
    return rows


def print_table(metrics: dict[str, Any], console) -> None:
    """Print the summary table to a rich console."""
    from rich.table import Table

    t = Table(title="shared-control: measured beside the paper")
    for h in ("figure", "quantity", "paper", "measured"):
        t.add_column(h)
    for r in headline_rows(metrics):
        t.add_row(*r)
    console.print(t)


_TWIN = (
    '**What the data is.** Unless the report says otherwise, the numbers come from the synthetic '
    "twin of the paper's protocol (`shared_control.data.synthetic`): 59-channel EMG built from "
    'muscle synergies over an electrode grid with per-subject gains and electrode shift, fatigue '
    "drift and noise; a 3-axis accelerometer from forearm orientation and each sub-task's motion; "
    'habitual sub-task orders from the profile with random loop repetitions, personal habits and '
    'slips; a weak EMG cue during the last repetition. It reproduces the protocol (6 ADLs, 75 sub-'
    "tasks, 4 subjects x 5 trials, 50 ms MAV frames), not the paper's recordings: its difficulty is"
    " calibrated so the paper's methods land near the paper's accuracies, so agreement with the "
    "paper's figures is by construction, and differences between methods on it are what it can "
    'show. See docs/data.md.'
)


def sections(metrics: dict[str, Any], stages: list[tuple[str, str]],
             out_dir: Path) -> list[Section]:
    """Report sections: the summary table, then one section per evaluation with its figure."""
    cfg = metrics.get("config", {})
    ds = metrics.get("dataset", {})
    intro = Section("Summary", paragraphs=[
        f"Data: {cfg.get('source', '?')} ({ds.get('n_trials', '?')} trials, "
        f"{len(ds.get('subjects', []))} subjects, {len(ds.get('adls', []))} ADLs, profile "
        f"`{ds.get('profile', '?')}`). D = {cfg.get('dim')}, seed {cfg.get('seed')}. Total time "
        f"{metrics.get('timings_s', {}).get('total', 0):.0f} s.",
    ], header=["figure", "quantity", "paper", "measured"], rows=headline_rows(metrics))
    if cfg.get("source") == "synthetic twin":
        intro.paragraphs.append(_TWIN)
    out = [intro]
    for key, label in stages:
        m = metrics.get(key, {})
        s = Section(label)
        if "skipped" in m:
            s.paragraphs.append(f"Skipped: {m['skipped']}")
        else:
            s.paragraphs += _notes(key, m)
            if (Path(out_dir) / f"{key}.png").exists():
                s.images.append(f"{key}.png")
        s.paragraphs.append(f"Time: {metrics.get('timings_s', {}).get(key, 0):.1f} s.")
        out.append(s)
    return out


def _by(d: dict, key: str = "mean") -> str:
    return ", ".join(f"{k} {_pct(v[key] if isinstance(v, dict) else v)}" for k, v in d.items())


def _notes(key: str, m: dict) -> list[str]:
    """Short paragraphs of numbers from one experiment's result (nothing recomputed)."""
    out: list[str] = []
    try:
        if key == "fig3a_adl":
            out.append("Leave-one-trial-out within each subject; accuracy over 5 s EMG windows "
                       "shifted by 2 s. Per subject: " + _by(m["per_subject"]) + ". Per ADL: "
                       + _by(m["per_adl"]) + ". The paper: 92.5% on average, every subject "
                       "above 91%.")
        elif key == "fig3b_subtask":
            out.append("One ROCKET classifier per (subject, ADL, fold) on the accelerometer plus "
                       "moving standard deviation and jerk, one window per segment. Per subject: "
                       + _by(m["per_subject"]) + ". Per ADL: " + _by(m["per_adl"]) + ".")
        elif key == "fig4a_intent":
            pm = m["per_model"]
            out.append("Ideal input: the true previous sub-task and the true last-repetition "
                       "indicator; every step from t = 1, repetitions included. DBN per ADL: "
                       + _by(pm["dbn"]["per_adl"]) + ".")
            out.append("Where the indicator helps (DBN minus Markov chain): "
                       + ", ".join(f"{k} {_pts(v)}" for k, v in m["indicator_gain"].items())
                       + "; it matters on the ADLs with recurrent sub-tasks.")
            dg = m.get("duration_gain") or {}
            if dg:
                out.append("Duration-aware hazard on the recurrent ADLs (beyond the paper): "
                           + ", ".join(f"{k.replace('_', ' ')} {_pts(v)}"
                                       for k, v in dg.items() if v is not None) + ".")
        elif key == "fig5_capacity":
            at = _get(m, "summary", "at_paper_dim") or {}
            if "two_pv" in at and at["two_pv"].get("analytical") is not None:
                out.append(f"At D = 10,000 the two-PV model recalls {_pct(at['two_pv']['mean'], 2)}"
                           f" of the 300 queries (analytical model with independent random "
                           f"vectors: {_pct(at['two_pv']['analytical'], 2)}); the paper reports "
                           "98.4%. Measured curves sit at or slightly below the analytical ones "
                           "because items share base vectors (the same actuation or force state "
                           "in many items); docs/recall.md discusses the gap to the paper.")
        elif key == "fig4b_integration":
            loss = m["loss"]["per_adl"]
            out.append("Loss against ideal input per ADL, uncorrected -> corrected: " + ", ".join(
                f"{a} {100 * v['integrated']:.1f} -> {100 * v['corrected']:.1f} pts"
                for a, v in loss.items()) + ".")
            l1 = m.get("layer1", {})
            out.append("Layer 1 on the same folds: sub-task classifier "
                       f"{_pct(_get(l1, 'subtask_accuracy', 'mean'))} per segment, EMG "
                       f"indicator {_pct(_get(l1, 'indicator_accuracy', 'mean'))} on recurrent "
                       f"segments, ADL {_pct(_get(l1, 'adl_window_accuracy', 'mean'))} per 5 s "
                       "window.")
        elif key == "closed_loop":
            out += [str(n) for n in m.get("notes", [])]
    except (KeyError, TypeError, ValueError):  # a result without the usual keys: no prose
        pass
    notes = m.get("notes") if key != "closed_loop" else None
    if isinstance(notes, str):
        out.append(notes)
    elif isinstance(notes, list):
        out += [str(n) for n in notes]
    return out
