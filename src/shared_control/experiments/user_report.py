"""The report's view of what the user of the hand gets: the *user* rows of the summary table
and the tables, notes and caption of the streaming and difficulty-sweep sections.

Every number is read from the results of :mod:`shared_control.experiments.streaming` and
:mod:`shared_control.experiments.closed_loop` (``metrics.json``); only the comparison with
:data:`~shared_control.experiments.streaming.TARGETS` is made here, from those numbers.
"""

from __future__ import annotations

from typing import Any

from shared_control.experiments.streaming import HELD_OUT_SUBJECTS, TARGETS, TUNING_SUBJECTS

__all__ = ["STREAM_HEADER", "section_notes", "section_table", "streaming_caption", "user_rows"]


def _pct(x: float | None, digits: int = 1) -> str:
    return "n/a" if x is None or x != x else f"{100 * x:.{digits}f}%"


def _get(d: dict, *keys, default=None):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def _ok(m: Any) -> bool:
    return isinstance(m, dict) and bool(m) and "skipped" not in m


def _verdict(ok: bool | None) -> str:
    return "" if ok is None else " (met)" if ok else " (not met)"


def _roles(names: list[str], held: list[str], tuning: list[str]) -> str:
    """``held-out S3, S4`` / ``tuning S1 (not held out)`` / a mix, for a table cell."""
    h = [s for s in names if s in held]
    t = [s for s in names if s in tuning]
    other = [s for s in names if s not in h and s not in t]
    parts = ([f"held-out {', '.join(h)}"] if h else []) + \
        ([f"tuning {', '.join(t)}"] if t else []) + ([", ".join(other)] if other else [])
    return "; ".join(parts) + ("" if h else " (not held out)")


def _num(x: Any) -> float | None:
    return None if not isinstance(x, int | float) or x != x else float(x)  # nan -> None


def user_rows(metrics: dict[str, Any]) -> list[list[str]]:
    """Rows of what the user of the hand gets (streaming, difficulty sweep, closed loop), each
    naming its subjects, with the target beside it and whether the measured number meets it."""
    held, tun = list(HELD_OUT_SUBJECTS), list(TUNING_SUBJECTS)
    rows: list[list[str]] = []
    m = metrics.get("streaming")
    if _ok(m) and m.get("report"):
        r, who = m["report"], _roles(m["report_subjects"], held, tun)
        acc = _num(r["accuracy"])
        maj = _get(m, "chance", "majority", "share")
        rows.append(["user", f"per-frame actuation accuracy, streaming, difficulty 1.0 ({who})",
                     f"target: >= {_pct(TARGETS['accuracy_at_1.0'], 0)}",
                     "-" if maj is None else _pct(maj),
                     _pct(acc) + _verdict(None if acc is None else
                                          acc >= TARGETS["accuracy_at_1.0"])])
        ratio = _num(r["changes_ratio"])
        rows.append(["user", f"  actuation changes per minute vs the truth's ({who})",
                     f"target: <= {TARGETS['changes_ratio']:.2f}x the truth's", "-",
                     f"{r['changes_per_min']:.1f} vs {r['true_changes_per_min']:.1f} /min = "
                     + ("n/a" if ratio is None else f"{ratio:.2f}x")
                     + _verdict(None if ratio is None else ratio <= TARGETS["changes_ratio"])])
        p50, p90 = _num(r["latency_ms_p50"]), _num(r["latency_ms_p90"])
        rows.append(["user", f"  transition latency p50 / p90 ({who})",
                     f"target: p50 <= {TARGETS['latency_ms_p50']:.0f} ms", "-",
                     ("n/a" if p50 is None else f"{p50:.0f} / {p90:.0f} ms")
                     + f", {r['n_missed']}/{r['n_transitions']} missed"
                     + _verdict(None if p50 is None else p50 <= TARGETS["latency_ms_p50"])])
        rows.append(["user", f"  harmful (hand opened on a held object): events / frames ({who})",
                     "-", "-", f"{r['harmful_events']} / {r['harmful_frames']} of "
                     f"{r['n_frames']:,} frames"])
    rows += _sweep_rows(metrics, TARGETS, held, tun)
    rows += _closed_loop_rows(metrics, TARGETS, held, tun)
    return rows


def _sweep_rows(metrics: dict, targets: dict, held: list[str],
                tuning: list[str]) -> list[list[str]]:
    m = metrics.get("difficulty_sweep")
    if not _ok(m):
        why = "not run" if m is None else str(m.get("left_out") or m.get("skipped", "not run"))
        return [["user", "per-frame actuation accuracy, difficulty 1.5 (held-out S3, S4)",
                 f"target: >= {_pct(targets['accuracy_at_1.5'], 0)}", "-", why]]
    rows = []
    who = _roles(m["report_subjects"], held, tuning)
    res = m["results"]
    for k, entry in enumerate(res.get("ours", [])):
        d = float(entry["difficulty"])
        if d <= 1.0:  # difficulty 1.0 is the streaming row above
            continue
        goal = targets.get(f"accuracy_at_{d:g}")
        acc = _num(entry["accuracy"])
        paper = _num(res["paper"][k]["accuracy"]) if len(res.get("paper", [])) > k else None
        rows.append(["user", f"  per-frame actuation accuracy, difficulty {d:g} ({who})",
                     "-" if goal is None else f"target: >= {_pct(goal, 0)}", "-",
                     _pct(acc) + ("" if paper is None else f" (paper's pipeline {_pct(paper)})")
                     + _verdict(None if goal is None or acc is None else acc >= goal)])
    return rows


def _closed_loop_rows(metrics: dict, targets: dict, held: list[str],
                      tuning: list[str]) -> list[list[str]]:
    m = metrics.get("closed_loop")
    goal = (f"target: >= {_pct(targets['closed_loop_success'], 0)} and >= "
            f"{_pct(targets['closed_loop_vs_oracle'], 0)} of the oracle's")
    if not _ok(m) or "controller" not in (m.get("success_rate") or {}):
        why = "not run" if m is None else str(m.get("skipped") or m.get("fit_error")
                                              or "no controller episodes")
        return [["user", "closed loop, object carried: controller vs oracle", goal, "-", why]]
    rate, drops = m["success_rate"], m.get("drops") or {}
    who = _roles([str(s) for s in m.get("subjects") or []], held, tuning)
    n = sum(e.get("driver") == "controller" for e in m.get("episodes") or [])
    ctrl, orc, ratio = rate["controller"], rate.get("oracle"), m.get("controller_vs_oracle")
    ok = ctrl >= targets["closed_loop_success"] and ratio is not None \
        and ratio >= targets["closed_loop_vs_oracle"]
    return [
        ["user", f"closed loop, object carried: controller vs oracle ({who}, {n} episodes)",
         goal, "-", f"{_pct(ctrl)} vs {_pct(orc)}"
         + ("" if ratio is None else f" = {_pct(ratio, 0)} of the oracle's") + _verdict(ok)],
        ["user", f"  closed loop drops: controller (oracle) ({who})",
         f"target: {targets['controller_drops']:.0f} controller drops", "-",
         f"{drops.get('controller', 0)} ({drops.get('oracle', 0)})"
         + _verdict(drops.get("controller", 0) <= targets["controller_drops"])],
        *_letgo_rows(m, who),
    ]


def _letgo_rows(m: dict, who: str) -> list[list[str]]:
    go = (m.get("letgo") or {}).get("controller")
    if not go or not go.get("n"):
        return []
    orc = (m.get("letgo") or {}).get("oracle") or {}
    return [["user", f"  closed loop let-go latency p50 / p90, missed ({who})",
             "- (opening on a held object once the release begins)", "-",
             f"{go['p50_ms']:.0f} / {go['p90_ms']:.0f} ms, {go['missed']} of {go['n']} missed"
             + ("" if orc.get("p50_ms") is None else
                f" (oracle {orc['p50_ms']:.0f} / {orc['p90_ms']:.0f} ms)")]]





def streaming_caption(m: dict) -> str:
    """Caption of the cause-breakdown figure (chance and ceiling from the result)."""
    ch = m.get("chance") or {}
    maj = _get(ch, "majority", "share")
    return ("Bars: the wrong frames of each subject's replayed trials split by the first cause "
            "that applies (warm-up, fail-safe, actuation policy, ADL wrong, sub-task tracking "
            "lag, other sub-task error, recall wrong; `shared_control.experiments.metrics`), "
            "as % of all the subject's frames, so a bar's length is 100% minus its per-frame "
            "accuracy. Ceiling: 0% wrong." + (
                "" if ch.get("uniform") is None else
                f" Chance: a uniform guess over the actuations is wrong on "
                f"{_pct(1 - ch['uniform'])} of the frames") + (
                "" if maj is None else
                f", always sending the most frequent true actuation "
                f"(`{_get(ch, 'majority', 'actuation')}`) on {_pct(1 - maj)}") + ".")


def _summary_cells(s: dict) -> list[str]:
    p50, p90 = _num(s["latency_ms_p50"]), _num(s["latency_ms_p90"])
    ratio = _num(s["changes_ratio"])
    return [f"{s['n_frames']:,}", _pct(s["accuracy"]),
            f"{s['changes_per_min']:.1f} ({s['true_changes_per_min']:.1f})",
            "n/a" if ratio is None else f"{ratio:.2f}x",
            ("n/a" if p50 is None else f"{p50:.0f} / {p90:.0f}")
            + f" ({s['n_missed']}/{s['n_transitions']})",
            f"{s['harmful_events']} / {s['harmful_frames']}", _pct(s["safe_share"])]


#: Columns of the streaming section's table.
STREAM_HEADER = ["subjects", "frames", "actuation accuracy", "changes/min (truth's)",
                 "changes ratio", "latency p50 / p90 ms (missed)", "harmful events / frames",
                 "fail-safe frames"]


def section_table(key: str, m: dict) -> tuple[list[str] | None, list[list[str]]]:
    """The table of a section (streaming: per subject and pooled; sweep: per level)."""
    if key == "streaming":
        rows = []
        for subj, summ in m["per_subject"].items():
            role = "held out" if subj in m["held_out_subjects"] else \
                "tuning" if subj in m["tuning_subjects"] else "other"
            rows.append([f"{subj} ({role})", *_summary_cells(summ)])
        for name, label in (("held_out", "held out"), ("tuning", "tuning"), ("all", "all")):
            names = m["subjects"] if name == "all" else m[f"{name}_subjects"]
            if m.get(name) and len(names) > 1:
                rows.append([f"pooled, {label}: {', '.join(names)}", *_summary_cells(m[name])])
        return list(STREAM_HEADER), rows
    if key == "difficulty_sweep":
        res = m["results"]
        names = list(res)
        subjects = list(m["report_subjects"])
        header = ["difficulty", *[f"{n} (pooled)" for n in names],
                  *[f"{names[-1]}, {s}" for s in subjects]]
        rows = []
        for k, d in enumerate(m["levels"]):
            level = f"{d:g}" if d % 1 else f"{d:.1f}"
            rows.append([level, *[_pct(res[n][k]["accuracy"]) for n in names],
                         *[_pct(res[names[-1]][k]["per_subject"].get(s)) for s in subjects]])
        return header, rows
    return None, []


def section_notes(key: str, m: dict) -> list[str]:
    """Paragraphs of the ``streaming`` or ``difficulty_sweep`` section (numbers from ``m``)."""
    out: list[str] = []
    if key == "streaming":
        r = m["report"]
        pooled = ("the held-out subjects " if m["report_is_held_out"] else
                  "every subject (no held-out subject in this data: no held-out claim) ")
        out.append(
            "Every subject's own `SharedController` (the defaults; "
            f"{m['controller'].split(', ', 1)[-1]}) is fitted on trials 0 .. n-2 of all its "
            "ADLs and the last trial of every ADL is replayed frame by frame from a fresh "
            "stream (`control.replay`). Settings were tuned on "
            f"{', '.join(m['tuning_subjects']) or 'S1, S2 (not in this data)'}; held out: "
            f"{', '.join(m['held_out_subjects']) or 'none'}. Pooled over {pooled}"
            f"{', '.join(m['report_subjects'])}: per-frame actuation accuracy "
            f"{_pct(r['accuracy'])}, {r['changes_per_min']:.1f} actuation changes /min "
            f"against the truth's {r['true_changes_per_min']:.1f}, transition latency p50 "
            f"{r['latency_ms_p50']:.0f} ms, {r['harmful_events']} harmful events. Fit "
            f"{m['fit_s']:.0f} s, replay {m['replay_s']:.0f} s (summed over subjects).")
        out.append("Columns: changes of the sent actuation per minute (the truth's in "
                   "brackets) and their ratio; latency from a true actuation change to the "
                   "first right frame (a transition not right within its segment or 5 s is "
                   "missed and counts 5 s in the percentiles); harmful = an opening actuation "
                   "sent while an object is held outside a release sub-task (an event is a run "
                   "of such frames); fail-safe = share of frames where the safe actuation "
                   "replaced the recalled one.")
        per = m.get("per_adl") or {}
        if per:
            out.append("Per ADL (" + ", ".join(m["report_subjects"]) + "): " + ", ".join(
                f"{a} {_pct(v['accuracy'])}" for a, v in per.items()) + ".")
    elif key == "difficulty_sweep":
        tw = m["twin"]
        on = ("the held-out subjects " if m["report_is_held_out"] else
              "every subject (none is held out in this data: no held-out claim) ")
        out.append(
            f"The twin ({tw['n_subjects']} subjects x {tw['n_trials']} trials, "
            f"{len(tw['adls'])} ADLs, seed {tw['seed']}) is generated again at difficulties "
            + ", ".join(f"{d:g}" for d in m["levels"]) + " (1.0 is the data of this report). "
            "At each level the paper's uncorrected pipeline (segment-end tracking on the "
            "classifier's labels, a 2-recognition ADL hysteresis) and ours (the controller's "
            "defaults) are fitted per subject on trials 0 .. n-2 and replayed on the last one, "
            f"on {on}" + ", ".join(m["report_subjects"]) + f". Time {m['seconds']:.0f} s for "
            f"{len(m['levels']) * len(m['pipelines']) * len(m['report_subjects'])} fits.")
    return out
