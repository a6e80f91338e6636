"""What the user gets, in the report: the streaming and difficulty-sweep stages, the *user* rows
of the summary table, their figures, and the closed-loop figure's rates.

One tiny run of the two new stages through ``run_all`` (the paper's stages left out): 4
subjects (so S3-S4 are held out) x 2 trials of one ADL, D = 1000, 168 kernels, sweep levels
1.0 and 1.5. Everything quoted by the report is checked against ``metrics.json``.
"""

from __future__ import annotations

import json
import re

import pytest
from matplotlib.figure import Figure
from matplotlib.ticker import PercentFormatter

from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments import closed_loop, metrics, pipeline, streaming, user_report
from shared_control.experiments.streaming import TARGETS

ADLS = ["drink_from_cup"]
NEW = ("streaming", "difficulty_sweep")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """``run_all`` with only the new stages; the figures saved, by file name."""
    out = tmp_path_factory.mktemp("report")
    profile = default_profile()
    data = generate(profile, n_subjects=4, n_trials=2, seed=0, adls=ADLS)
    cfg = pipeline.Config(dim=1000, n_kernels=168, capacity_seeds=1, closed_loop=False,
                          data_seed=0, sweep_levels=(1.0, 1.5), full=True)
    original = pipeline._stages
    saved: dict[str, Figure] = {}
    save = Figure.savefig

    def capture(self, path, *a, **k):
        saved[str(path).rsplit("/", 1)[-1]] = self
        return save(self, path, *a, **k)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pipeline, "_stages", lambda *a: [s for s in original(*a) if s[0] in NEW])
        mp.setattr(Figure, "savefig", capture)
        pipeline.run_all(data, profile, out, cfg)
    return {"out": out, "metrics": json.loads((out / "metrics.json").read_text()),
            "md": (out / "report.md").read_text(), "html": (out / "report.html").read_text(),
            "figures": saved}


def _row(md: str, start: str) -> list[str]:
    """The cells of the first Markdown table row whose quantity starts with ``start``."""
    for line in md.splitlines():
        cells = [c.strip().replace("&emsp;", "") for c in line.strip("|").split("|")]
        if len(cells) > 1 and cells[1].startswith(start):
            return cells
    raise AssertionError(f"no row {start!r}")


def test_summary_rows_quote_metrics_json_with_subjects_and_verdicts(run):
    m, md = run["metrics"], run["md"]
    r = m["streaming"]["report"]
    assert m["streaming"]["report_subjects"] == ["S3", "S4"]
    assert m["streaming"]["report_is_held_out"] is True
    acc = _row(md, "per-frame actuation accuracy, streaming, difficulty 1.0 (held-out S3, S4)")
    met = "(met)" if r["accuracy"] >= TARGETS["accuracy_at_1.0"] else "(not met)"
    assert acc[2] == "target: >= 90%"
    assert acc[4] == f"{100 * r['accuracy']:.1f}% {met}"
    assert acc[3] == f"{100 * m['streaming']['chance']['majority']['share']:.1f}%"
    ch = _row(md, "actuation changes per minute")
    ok = "(met)" if r["changes_ratio"] <= 1.25 else "(not met)"
    assert ch[4] == (f"{r['changes_per_min']:.1f} vs {r['true_changes_per_min']:.1f} /min = "
                     f"{r['changes_ratio']:.2f}x {ok}")
    lat = _row(md, "transition latency p50 / p90 (held-out S3, S4)")
    ok = "(met)" if r["latency_ms_p50"] <= 300 else "(not met)"
    assert lat[4] == (f"{r['latency_ms_p50']:.0f} / {r['latency_ms_p90']:.0f} ms, "
                      f"{r['n_missed']}/{r['n_transitions']} missed {ok}")
    harm = _row(md, "harmful")
    assert harm[4] == f"{r['harmful_events']} / {r['harmful_frames']} of {r['n_frames']:,} frames"
    # difficulty 1.5 comes from the sweep, ours beside the paper's pipeline
    sw = m["difficulty_sweep"]["results"]
    ours, paper = sw["ours"][1]["accuracy"], sw["paper"][1]["accuracy"]
    row = _row(md, "per-frame actuation accuracy, difficulty 1.5 (held-out S3, S4)")
    ok = "(met)" if ours >= TARGETS["accuracy_at_1.5"] else "(not met)"
    assert row[2] == "target: >= 85%"
    assert row[4] == f"{100 * ours:.1f}% (paper's pipeline {100 * paper:.1f}%) {ok}"
    # no closed loop in this run: said, not hidden
    assert _row(md, "closed loop, object carried")[4] == "not run"


def test_streaming_section_has_every_subject_and_the_pooled_held_out(run):
    m, md = run["metrics"]["streaming"], run["md"]
    assert list(m["per_subject"]) == ["S1", "S2", "S3", "S4"]
    assert m["tuning_subjects"] == ["S1", "S2"] and m["held_out_subjects"] == ["S3", "S4"]
    for s, summ in m["per_subject"].items():
        role = "held out" if s in ("S3", "S4") else "tuning"
        cells = next(c for c in (ln.strip("|").split("|") for ln in md.splitlines())
                     if c[0].strip() == f"{s} ({role})")
        assert cells[2].strip() == f"{100 * summ['accuracy']:.1f}%"
        assert cells[1].strip() == f"{summ['n_frames']:,}"
    pooled = next(ln for ln in md.splitlines() if ln.startswith("| pooled, held out: S3, S4"))
    assert f"| {100 * m['held_out']['accuracy']:.1f}% |" in pooled
    # one replayed trial (the last) per subject and ADL
    assert m["test_trials"] == {s: [1] for s in ("S1", "S2", "S3", "S4")}
    assert m["held_out"]["n_trials"] == 2 and m["all"]["n_trials"] == 4
    assert "## What the user gets: streaming actuation" in md
    assert "## What the user gets: accuracy vs twin difficulty" in md


def test_causes_add_up_and_the_figure_is_readable(run):
    m = run["metrics"]["streaming"]
    for summ in [*m["per_subject"].values(), m["held_out"], m["all"]]:
        assert set(summ["cause_share"]) == set(metrics.CAUSES)
        assert summ["accuracy"] + sum(summ["cause_share"].values()) == pytest.approx(1.0)
    assert "streaming.png" in run["metrics"]["figures"]
    fig = run["figures"]["streaming.png"]
    ax = fig.axes[0]
    assert isinstance(ax.xaxis.get_major_formatter(), PercentFormatter)
    assert "%" in ax.get_xlabel() and ax.get_xlim()[0] == 0
    (legend,) = fig.legends  # outside the axes, one entry per cause
    assert [t.get_text() for t in legend.get_texts()] == [
        streaming.CAUSE_LABELS[c] for c in metrics.CAUSES]
    assert {t.get_fontsize() for t in legend.get_texts()} == {10}
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == ["S1 (tuning)", "S2 (tuning)", "S3 (held out)", "S4 (held out)",
                      "held out, pooled", "all subjects, pooled"]
    # the caption's chance is the result's
    wrong = 1 - m["chance"]["majority"]["share"]
    assert f"on {100 * wrong:.1f}%" in run["md"]


def test_sweep_at_difficulty_1_is_the_streaming_stage(run):
    m = run["metrics"]
    sw = m["difficulty_sweep"]
    assert sw["levels"] == [1.0, 1.5] and sw["report_subjects"] == ["S3", "S4"]
    assert sw["twin"] == {"n_subjects": 4, "n_trials": 2, "adls": ADLS, "seed": 0}
    # level 1.0 regenerates the report's twin: the same fits give the same frames
    at1 = sw["results"]["ours"][0]
    for s in ("S3", "S4"):
        assert at1["per_subject"][s] == m["streaming"]["per_subject"][s]["accuracy"]
    assert at1["accuracy"] == m["streaming"]["held_out"]["accuracy"]
    table = [ln for ln in run["md"].splitlines() if ln.startswith("| 1.5 |")]
    assert table == [f"| 1.5 | {100 * sw['results']['paper'][1]['accuracy']:.1f}% | "
                     f"{100 * sw['results']['ours'][1]['accuracy']:.1f}% | "
                     f"{100 * sw['results']['ours'][1]['per_subject']['S3']:.1f}% | "
                     f"{100 * sw['results']['ours'][1]['per_subject']['S4']:.1f}% |"]
    fig = run["figures"]["difficulty_sweep.png"]
    ax = fig.axes[0]
    assert isinstance(ax.yaxis.get_major_formatter(), PercentFormatter)
    assert "%" in ax.get_ylabel() and ax.get_ylim() == (0, 1.04)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(t.startswith("chance") for t in texts) and any("target" in t for t in texts)
    assert "held out: S3, S4" in ax.get_title()
    assert run["metrics"]["timings_s"]["difficulty_sweep"] > 0
    assert run["html"].count("src='data:image/png;base64,") == 2


def _metrics(acc=0.95, ratio=1.1, p50=250.0, ctrl=0.92, orc=0.95, drops=0,
             report=("S3", "S4")) -> dict:
    summ = {"accuracy": acc, "changes_ratio": ratio, "changes_per_min": 10.0,
            "true_changes_per_min": 10.0 / ratio, "latency_ms_p50": p50, "latency_ms_p90": 900.0,
            "n_missed": 1, "n_transitions": 20, "harmful_events": 0, "harmful_frames": 0,
            "n_frames": 1000}
    return {"streaming": {"report": summ, "report_subjects": list(report),
                          "chance": {"majority": {"share": 0.3}}},
            "closed_loop": {"success_rate": {"oracle": orc, "controller": ctrl},
                            "drops": {"oracle": 0, "controller": drops},
                            "controller_vs_oracle": round(ctrl / orc, 4), "subjects": ["S3"],
                            "episodes": [{"driver": "controller"}] * 6}}


@pytest.mark.parametrize("change, row, verdict", [
    ({}, "per-frame actuation accuracy, streaming", "(met)"),
    ({"acc": 0.89}, "per-frame actuation accuracy, streaming", "(not met)"),
    ({"ratio": 1.3}, "  actuation changes", "(not met)"),
    ({"p50": 301.0}, "  transition latency", "(not met)"),
    ({}, "closed loop, object carried", "(met)"),
    ({"ctrl": 0.89, "orc": 0.9}, "closed loop, object carried", "(not met)"),  # below 90%
    ({"ctrl": 0.95, "orc": 1.0}, "closed loop, object carried", "(met)"),  # at both targets
    ({"ctrl": 0.92, "orc": 1.0}, "closed loop, object carried", "(not met)"),  # 92% < 95%
    ({"drops": 1}, "  closed loop drops", "(not met)"),
])
def test_verdicts_follow_the_numbers(change, row, verdict):
    rows = user_report.user_rows(_metrics(**change))
    (cells,) = [r for r in rows if r[1].startswith(row)]
    assert cells[4].endswith(verdict)


def test_subjects_are_named_and_tuning_ones_are_no_held_out_claim():
    rows = user_report.user_rows(_metrics(report=("S1", "S2")))
    assert "(tuning S1, S2 (not held out))" in rows[0][1]
    assert "(held-out S3, 6 episodes)" in rows[-2][1]
    # without the sweep the difficulty-1.5 target is still listed, as not run
    assert any("difficulty 1.5" in r[1] and r[4] == "not run" for r in rows)


def test_no_sweep_flag_and_user_data_skip_the_sweep():
    from shared_control.cli import build_parser

    args = build_parser().parse_args(["demo", "--no-sweep"])
    assert args.no_sweep is True
    assert not build_parser().parse_args(["demo"]).no_sweep
    keys = [k for k, *_ in pipeline._stages(None, None, pipeline.Config(data_seed=0))]
    assert keys.index("streaming") < keys.index("difficulty_sweep") < keys.index("closed_loop")
    off = pipeline.Config(data_seed=0, difficulty_sweep=False)
    assert "difficulty_sweep" not in [k for k, *_ in pipeline._stages(None, None, off)]
    # the quick run keeps the stage, to say it left the sweep out and how to run it
    quick = {k: run for k, _, run, _ in pipeline._stages(None, None, pipeline.Config(data_seed=0))}
    assert "--full" in quick["difficulty_sweep"]()["skipped"]
    # evaluate on a user's file: no twin to regenerate
    assert "difficulty_sweep" not in [k for k, *_ in pipeline._stages(None, None,
                                                                       pipeline.Config())]
    assert "skipped" in streaming.run_sweep(None, None, data_seed=None)


def test_closed_loop_figure_shows_success_drops_and_the_oracle(tmp_path, monkeypatch):
    saved: list[Figure] = []
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: saved.append(self)
                        or save(self, *a, **k))
    per = {"open_jar": {"n_episodes": 2, "oracle_success": 1.0, "oracle_drops": 0,
                        "controller_success": 0.5, "controller_drops": 1}}
    result = {"per_adl": per, "traces": [], "success_rate": {"oracle": 1.0, "controller": 0.5},
              "drops": {"oracle": 0, "controller": 1}, "controller_vs_oracle": 0.5,
              "subjects": ["S1"]}
    closed_loop.plot(result, tmp_path / "cl.png")
    ax = saved[0].axes[0]
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == ["oracle: 100% success, 0 drops", "controller: 50% success, 1 drops"]
    assert "S1" in ax.get_title() and "controller / oracle = 50%" in ax.get_title()
    assert re.search(r"\d drop", " ".join(t.get_text() for t in ax.texts))


def test_the_streaming_runs_import_first_as_a_joblib_worker_does():
    # a joblib worker unpickling _fit_and_replay (n_jobs > 1) imports metrics afresh
    import subprocess
    import sys

    code = ("import shared_control.experiments.metrics as m; "
            "assert m._fit_and_replay and m.evaluate and m.summarize")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_closed_loop_letgo_latency_is_reported_beside_the_oracles():
    m = _metrics()
    m["closed_loop"]["letgo"] = {"controller": {"n": 12, "missed": 2, "p50_ms": 350.0,
                                                "p90_ms": 2400.0},
                                 "oracle": {"n": 12, "missed": 0, "p50_ms": 0.0, "p90_ms": 0.0}}
    (cells,) = [r for r in user_report.user_rows(m) if "let-go" in r[1]]
    assert cells[4] == "350 / 2400 ms, 2 of 12 missed (oracle 0 / 0 ms)"
    # Without let-go transitions (or an older result) there is no row.
    assert not [r for r in user_report.user_rows(_metrics()) if "let-go" in r[1]]
