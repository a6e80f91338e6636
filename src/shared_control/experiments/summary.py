"""Headline numbers of every evaluation beside the paper's, for the report and the console.

Every number here is read from the metrics dict the experiments (and
:func:`shared_control.experiments.pipeline.run_all`) returned; nothing is recomputed. One unit
convention throughout: accuracies in %, differences in percentage points (pts), and a *loss* is
always ideal minus measured (positive = below ideal), the sign the Fig. 4b title uses.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.table import Table

from shared_control.experiments import user_report
from shared_control.experiments.report import Figure, Section
from shared_control.experiments.user_report import _get, _ok

__all__ = ["HEADER", "REPORT_ORDER", "headline_rows", "print_table", "sections"]

#: Columns of the summary table.
HEADER = ["figure", "quantity", "paper", "chance", "measured"]

#: Report sections in the paper's order, then what goes beyond it. ``correction`` is a view of
#: the ``fig4b_integration`` result (the same folds, with error correction).
REPORT_ORDER = ("fig3a_adl", "fig3b_subtask", "fig4a_intent", "fig4b_integration",
                "fig5_capacity", "correction", "streaming", "difficulty_sweep", "closed_loop",
                "filmstrip")


def _pct(x: float | None, digits: int = 1) -> str:
    return "n/a" if x is None else f"{100 * x:.{digits}f}%"


def _pts(x: float | None) -> str:
    if x is None:
        return "n/a"
    v = round(100 * x, 1)
    return "±0.0 pts" if v == 0 else f"{v:+.1f} pts"


def _loss(x: float | None) -> str:
    """A loss (ideal minus measured, a fraction) in points: positive = below ideal."""
    if x is None:
        return "loss n/a"
    return f"loss {100 * x:.1f} pts" + (" (above ideal)" if x < -0.0005 else "")


def _chance(metrics: dict, key: str) -> str:
    c = _get(metrics, "chance", key)
    return "-" if c is None else _pct(c)


def headline_rows(metrics: dict[str, Any]) -> list[list[str]]:
    """Rows ``[figure, quantity, paper, chance, measured]`` of the summary table, in the
    report's order (sub-rows start with two spaces)."""
    rows: list[list[str]] = []
    m = metrics.get("fig3a_adl")
    if _ok(m):
        rows.append(["Fig. 3a", "ADL from EMG (HDC), leave-one-trial-out (lowest subject)",
                     "92.5% (> 91%)", _chance(metrics, "fig3a_adl"),
                     f"{_pct(m['mean_accuracy'])} ({_pct(m['min_subject_accuracy'])})"])
        if m.get("indicator_balanced_accuracy") is not None:
            rows.append(["Fig. 3a", "  EMG last-repetition indicator (balanced accuracy)", "-",
                         "50.0%", _pct(m["indicator_balanced_accuracy"])])
    m = metrics.get("fig3b_subtask")
    if _ok(m):
        rows.append(["Fig. 3b", "sub-task from accelerometer (ROCKET), given the ADL", "91.7%",
                     _chance(metrics, "fig3b_subtask"), _pct(m["mean_accuracy"])])
    m = metrics.get("fig4a_intent")
    if _ok(m):
        pm = m["per_model"]
        majority = _pct(_get(pm, "most_frequent", "mean")) if "most_frequent" in pm else "-"
        rows.append(["Fig. 4a", "next sub-task, ideal input (DBN, true indicator)", "92%",
                     majority, _pct(pm["dbn"]["mean"])])
        rows.append(["Fig. 4a", "  baseline: Markov chain (no indicator)", "-", majority,
                     _pct(pm["markov"]["mean"])])
        if "dbn_noisy" in pm:
            rows.append(["Fig. 4a", "  DBN, indicator flipped 10% (EMG-indicator stand-in)", "-",
                         majority, _pct(pm["dbn_noisy"]["mean"])])
    m = metrics.get("fig4b_integration")
    if _ok(m):
        rows += _integration_rows(m, metrics)
    m = metrics.get("fig5_capacity")
    if _ok(m):
        rows += _capacity_rows(m, _chance(metrics, "fig5_capacity"))
    m = metrics.get("fig4b_integration")
    if _ok(m):
        rows += _correction_rows(m, metrics)
    m = metrics.get("fig5_capacity")
    if _ok(m):
        rows += _capacity_beyond_rows(m)
    rows += user_report.user_rows(metrics)
    return rows


def _majority(metrics: dict) -> str:
    v = _get(metrics, "fig4a_intent", "per_model", "most_frequent", "mean")
    return "-" if v is None else _pct(v)


def _integration_rows(m: dict, metrics: dict) -> list[list[str]]:
    chance = _majority(metrics)
    return [
        ["Fig. 4b", "next sub-task, ideal input (true sub-task and indicator)", "92%", chance,
         _pct(_get(m, "ideal", "mean"))],
        ["Fig. 4b", "  true sub-task, EMG indicator (the paper's Fig. 4a input)", "92%", chance,
         _pct(_get(m, "ideal_emg_indicator", "mean"))],
        ["Fig. 4b", "next sub-task, integrated (layer 1 -> layer 2); loss vs ideal",
         "about 10 pts loss", chance,
         f"{_pct(_get(m, 'integrated', 'mean'))} ({_loss(_get(m, 'loss', 'integrated'))})"],
    ]


def _correction_rows(m: dict, metrics: dict) -> list[list[str]]:
    chance = _majority(metrics)
    rows = [["beyond", "integrated with error correction (forward filtering); loss vs ideal",
             "target: loss <= 3 pts", chance,
             f"{_pct(_get(m, 'corrected', 'mean'))} ({_loss(_get(m, 'loss', 'corrected'))})"]]
    fo = _get(m, "corrected_first_order", "mean")
    if fo is not None:
        rows.append(["beyond", "  the same, first-order filter only (no habit context)",
                     "target: loss <= 3 pts", chance,
                     f"{_pct(fo)} ({_loss(_get(m, 'loss', 'corrected_first_order'))})"])
    so = _get(m, "ideal_second_order", "mean")
    if so is not None:
        rows.append(["beyond", "  corrected vs the same second-order model with ideal input",
                     "target: loss <= 3 pts", chance,
                     f"{_pct(so)} ideal "
                     f"({_loss(_get(m, 'loss', 'corrected_vs_second_order_ideal'))})"])
    act = _get(m, "actuation", "oracle_segmentation", "corrected", "mean")
    if act is not None:
        rows.append(["beyond", "actuation accuracy per frame, segment ends known (corrected)",
                     "-", "-", _pct(act)])
    stream = _get(m, "actuation", "streaming", "corrected", "accuracy")
    if stream is not None:
        subj = _get(m, "actuation", "streaming", "subject")
        rows.append(["beyond", f"actuation accuracy per frame, streaming controller ({subj})",
                     "-", "-", _pct(stream)])
    return rows


def _capacity_rows(m: dict, chance: str) -> list[list[str]]:
    dims = m["dims"]
    k = dims.index(10_000) if 10_000 in dims else len(dims) - 1
    d = f"D={dims[k]:,}"
    rows = []
    tp = m["variants"].get("two_pv")
    if tp:
        pv = [tp["per_pv"][name]["mean"][k] for name in tp["pv_names"]]
        rows.append(["Fig. 5", f"recall, two PVs, {d} (overall / PV1 / PV2)",
                     "98.4% / 97.9% / 100% (D=10,000)", chance,
                     f"{_pct(tp['mean'][k])} / {_pct(pv[0])} / {_pct(pv[1])}"])
    for v in ("pruned", "naive"):
        if v in m["variants"]:
            rows.append(["Fig. 5", f"  recall, {v}, {d}", "below two PVs", chance,
                         _pct(m["variants"][v]["mean"][k])])
    reach = _get(m, "summary", "min_dim_reaching_target") or {}
    if "two_pv" in reach:
        rows.append(["Fig. 5", "  smallest swept D with mean recall >= 98.4%, two PVs", "-", "-",
                     "none swept" if reach["two_pv"] is None else f"D={reach['two_pv']:,}"])
    return rows


def _capacity_beyond_rows(m: dict) -> list[list[str]]:
    reach = _get(m, "summary", "min_dim_reaching_target") or {}
    return [["beyond", f"smallest swept D with mean recall >= 98.4%, {v.replace('_', ' ')}",
             "-", "-", "none swept" if reach[v] is None else f"D={reach[v]:,}"]
            for v in ("per_adl", "corrected") if v in reach]


def print_table(metrics: dict[str, Any], console) -> None:
    """Print the summary table (and the data warnings) to a rich console."""
    t = Table(title="shared-control: measured beside the paper")
    for h in HEADER:
        t.add_column(h, overflow="fold")
    for r in headline_rows(metrics):
        t.add_row(*r)
    console.print(t)
    for w in metrics.get("warnings") or []:
        console.print(f"warning: {w['text']}")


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

_CONVENTIONS = (
    "**How to read it.** Accuracies are in %; differences are in percentage points (pts); a "
    "*loss* is the ideal-input accuracy minus the measured one (positive = below ideal), in the "
    "table and in the Fig. 4b title alike. The *chance* column is what a guess without the "
    "signal scores: a uniform guess over the ADLs (Fig. 3a) or over an ADL's sub-tasks (Fig. "
    "3b), 50% for the balanced last-repetition indicator, always predicting the most frequent "
    "sub-task (Figs. 4a, 4b), a uniform guess over the actuations (Fig. 5) and always sending "
    "the most frequent true actuation (the per-frame actuation of the *user* rows). The *user* "
    "rows are what the user of the hand gets from the streaming controller, each naming the "
    "subjects it is measured on: settings were tuned on S1-S2, so only S3-S4 make a held-out "
    "claim; their *paper* column holds the target and the measured cell says whether it is met. "
    "Each figure's caption says what its bars and error bars are."
)

_TITLES = {
    "fig3a_adl": "Fig. 3a: ADL from EMG (HDC)",
    "fig3b_subtask": "Fig. 3b: sub-task from accelerometer (ROCKET)",
    "fig4a_intent": "Fig. 4a: next sub-task, ideal input (DBN)",
    "fig4b_integration": "Fig. 4b: integrated layers (layer 1 -> layer 2)",
    "fig5_capacity": "Fig. 5: recall capacity (HDC program vectors)",
    "correction": "Beyond the paper: error correction of the integrated layers",
    "streaming": "What the user gets: streaming actuation",
    "difficulty_sweep": "What the user gets: accuracy vs twin difficulty",
    "closed_loop": "Closed loop: MuJoCo Shadow hand",
    "filmstrip": "Closed loop: one episode of the fitted controller",
}


def _captions(metrics: dict) -> dict[str, str]:
    ch = metrics.get("chance") or {}

    def chance(key: str, what: str) -> str:
        return f" Chance ({what}): {_pct(ch[key])}." if ch.get(key) is not None else ""

    return {
        "fig3a_adl": (
            "Bars: accuracy per subject and ADL over the 5 s windows of the held-out trials "
            "(leave-one-trial-out within each subject); *overall*: the subject's pooled "
            "accuracy. Error bars: ± one standard deviation over the held-out trials (overall: "
            "over the folds), clipped to 0–100%. Dashed line: the paper's mean."
            + chance("fig3a_adl", "uniform guess over the ADLs")),
        "fig3b_subtask": (
            "Bars: accuracy per subject and ADL over the segments of the held-out trials, the "
            "ADL given. Error bars: ± one standard deviation over the held-out trials (overall: "
            "over the ADLs), clipped to 0–100%. Dashed line: the paper's mean; dotted: chance."
            + chance("fig3b_subtask", "uniform guess over the ADL's sub-tasks")),
        "fig4a_intent": (
            "Left: accuracy per ADL, mean over subjects; error bars: ± one standard deviation "
            "over subjects (*mean*: over the subject means). Right: each subject's pooled "
            "accuracy (no error bars). Dashed line: the paper's mean. Dotted segments: chance, "
            "the most frequent sub-task of each ADL."),
        "fig4b_integration": (
            "Left: next sub-task accuracy per ADL with ideal input, the integrated layers and "
            "the corrected ones, mean over subjects; error bars: ± one standard deviation over "
            "subjects (*mean*: none). The title's loss is ideal minus measured (positive = below "
            "ideal). Right: per-frame actuation accuracy (no error bars)."
            + " Dotted segments: chance, a uniform guess over the ADL's sub-tasks."
            + (f" The most frequent sub-task (Fig. 4a) scores {_majority(metrics)}."
               if _majority(metrics) != "-" else "")),
        "fig5_capacity": (
            "Lines: mean recall accuracy over the seeds; shaded band: ± one standard deviation "
            "over the seeds; dashed: the analytical model with independent random vectors; "
            "markers: the paper's values at D = 10,000; dotted grey line: the 98.4% target."
            + chance("fig5_capacity", "uniform guess over the actuations")),
        "filmstrip": (
            "Frames of the episode in time order, each with its side strip: the true sub-task "
            "and actuation beside the ones the controller decided (green when they agree, red "
            "when not), the force state and whether the object is held up."),
        "closed_loop": (
            "Left: per ADL, the share of episodes in which the object was carried without a "
            "drop, with the true actuations (oracle) and with the fitted controller; one "
            "episode per ADL and placement seed, so no error bars. Right: one trial's episodes, "
            "the object height under strips of the actuation the hand drove, the true "
            "actuation, the force state and the stretches the profile has the object carried. "
            "The legend gives each driver's overall success and drops; the bar labels the "
            "drops per ADL."),
        "streaming": user_report.streaming_caption(metrics.get("streaming") or {}),
        "difficulty_sweep": (
            "Lines: per-frame actuation accuracy pooled over the replayed frames of the subjects "
            "in the title (one fit per subject and level, so no error bars); bars of the target "
            "at the levels that have one; dotted: a uniform guess over the actuations."),
    }



def _warnings_for(metrics: dict, key: str) -> list[str]:
    key = "fig4b_integration" if key == "correction" else key
    return [w["text"] for w in metrics.get("warnings") or [] if key in w.get("figures", ())]


def sections(metrics: dict[str, Any], stages: list[tuple[str, str]],
             out_dir: Path) -> list[Section]:
    """Report sections: the summary table, then one section per evaluation with its figure,
    in :data:`REPORT_ORDER` (the paper's order, then what goes beyond it).

    Parameters
    ----------
    metrics : dict
        What :func:`~shared_control.experiments.pipeline.run_all` wrote to ``metrics.json``;
        ``metrics["figures"]`` lists the PNGs written by this run.
    stages : list of (key, label)
        The stages that ran (others are left out).
    out_dir : Path
        The report folder.
    """
    cfg = metrics.get("config", {})
    ds = metrics.get("dataset", {})
    intro = Section("Summary", paragraphs=[
        f"Data: {cfg.get('source', '?')} ({ds.get('n_trials', '?')} trials, "
        f"{len(ds.get('subjects', []))} subjects, {len(ds.get('adls', []))} ADLs, profile "
        f"`{ds.get('profile', '?')}`). D = {cfg.get('dim')}, {cfg.get('n_kernels')} ROCKET "
        f"kernels, seed {cfg.get('seed')}. Total time "
        f"{metrics.get('timings_s', {}).get('total', 0):.0f} s.", _CONVENTIONS,
    ], header=list(HEADER), rows=headline_rows(metrics),
        warnings=[w["text"] for w in metrics.get("warnings") or []])
    if cfg.get("source") == "synthetic twin":
        intro.paragraphs.append(_TWIN)
    out = [intro]
    ran = dict(stages)
    figures = set(metrics.get("figures") or [])
    captions = _captions(metrics)
    for key in REPORT_ORDER:
        src = "fig4b_integration" if key == "correction" else key
        if src not in ran:
            continue
        m = metrics.get(src, {})
        s = Section(_TITLES.get(key, ran[src]), warnings=_warnings_for(metrics, key))
        if "skipped" in m:
            s.paragraphs.append(f"Skipped: {m['skipped']}")
        else:
            s.paragraphs += _notes(key, m)
            try:
                s.header, s.rows = user_report.section_table(key, m)
            except (KeyError, TypeError, IndexError):  # a result without the usual keys
                s.header, s.rows = None, []
            png = f"{src}.png"
            if key != "correction" and png in figures and (Path(out_dir) / png).exists():
                s.images.append(Figure(png, captions.get(key, "")))
        if key != "correction":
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
            loss = m["loss"]
            out.append("Ideal input is the true previous sub-task and indicator; integrated input "
                       "is layer 1's recognition of them on the held-out trial. Loss against "
                       f"ideal input: {_loss(loss.get('integrated'))} on average (the paper: "
                       "about 10 pts). Per ADL: " + ", ".join(
                           f"{a} {100 * v['integrated']:.1f} pts"
                           for a, v in loss["per_adl"].items()) + ".")
            l1 = m.get("layer1", {})
            out.append("Layer 1 on the same folds: sub-task classifier "
                       f"{_pct(_get(l1, 'subtask_accuracy', 'mean'))} per segment, EMG "
                       f"indicator {_pct(_get(l1, 'indicator_accuracy', 'mean'))} on recurrent "
                       f"segments, ADL {_pct(_get(l1, 'adl_window_accuracy', 'mean'))} per 5 s "
                       "window.")
        elif key == "correction":
            loss = m["loss"]
            out.append("The same folds as Fig. 4b, with error correction: a forward filter over "
                       "the current sub-task folds the classifier's posterior into the DBN's "
                       "prior instead of trusting its label (the corrected bars of the Fig. 4b "
                       f"figure above). Loss against ideal input: {_loss(loss.get('integrated'))}"
                       f" uncorrected, {_loss(loss.get('corrected'))} corrected. Per ADL, "
                       "uncorrected -> corrected (pts, positive = below ideal): " + ", ".join(
                           f"{a} {100 * v['integrated']:.1f} -> {100 * v['corrected']:.1f}"
                           for a, v in loss["per_adl"].items()) + ".")
        elif key in ("streaming", "difficulty_sweep"):
            out += user_report.section_notes(key, m)
        elif key == "closed_loop":
            out += [str(n) for n in m.get("notes", [])]
        elif key == "filmstrip":
            out.append(f"Trial {m['trial']} (held out) played in the simulated hand by a "
                       f"controller fitted on the user's {m['n_training_trials']} other trials: "
                       f"its first {m['frames_played']} frames, one tile every "
                       f"{m['every_frames']} frames. Actuation "
                       f"agreement with the profile on these frames: "
                       f"{_pct(m.get('actuation_agreement'))}. `shared-control sim` writes "
                       "the same view as a video.")
    except (KeyError, TypeError, ValueError):  # a result without the usual keys: no prose
        pass
    notes = m.get("notes") if key not in ("closed_loop", "correction") else None
    if isinstance(notes, str):
        out.append(notes)
    elif isinstance(notes, list):
        out += [str(n) for n in notes]
    return out
