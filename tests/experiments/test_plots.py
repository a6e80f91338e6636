"""The report's figures (Figs. 3a, 3b, 4a, 4b, 5): each is a PNG with a percent y axis, a
labelled chance line, and error bars said in a title or legend.

Figs. 4a and 5 come from tiny real runs; Figs. 3 and 4b (slow to run) from hand-made results
with the keys their plots read.
"""

from __future__ import annotations

import pytest
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import PercentFormatter

from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments import capacity, integration, intent, recognition

PNG = b"\x89PNG\r\n\x1a\n"
ADLS = ["open_jar", "drink_from_cup"]


@pytest.fixture
def figures(monkeypatch):
    """Every figure saved during the test, in order."""
    saved: list[Figure] = []
    original = Figure.savefig

    def capture(self, *args, **kwargs):
        saved.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", capture)
    return saved


@pytest.fixture(scope="module")
def dataset():
    return generate(default_profile(), n_subjects=2, n_trials=3, seed=0, adls=ADLS)


def _is_png(path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG


def _chance_artists(ax) -> list:
    """Lines and line collections of ``ax`` whose legend label mentions chance."""
    return [a for a in (*ax.lines, *ax.collections)
            if isinstance(a, Line2D | LineCollection) and "chance" in str(a.get_label())]


def _legend_texts(fig: Figure) -> list[str]:
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes)]
    return [t.get_text() for lg in legends if lg is not None for t in lg.get_texts()]


def _text(fig: Figure) -> str:
    titles = [ax.get_title() for ax in fig.axes]
    return "\n".join([*titles, *_legend_texts(fig)])


def _check(fig: Figure, path, *, chance_axes: int) -> None:
    assert _is_png(path)
    assert len(fig.axes) >= chance_axes
    for ax in fig.axes[:chance_axes]:
        assert _chance_artists(ax), f"no chance line in {ax.get_title()!r}"
        assert any("chance" in t for t in _legend_texts(fig))
    for ax in fig.axes:
        fmt = ax.yaxis.get_major_formatter()
        if ax.get_ylabel():  # the accuracy axes (Fig. 4b's actuation panel is horizontal)
            assert isinstance(fmt, PercentFormatter)
            assert "%" in ax.get_ylabel()
            lo, hi = ax.get_ylim()
            assert lo == 0 and hi <= 1.05 * fmt.xmax
    for t in _legend_texts(fig):
        assert "\n" not in t


def _legend_font_sizes(fig: Figure) -> list[float]:
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes)]
    return [t.get_fontsize() for lg in legends if lg is not None for t in lg.get_texts()]


# ------------------------------------------------------------------- Fig. 3 (hand-made data)
def _recognition_result(paper: float) -> dict:
    cell = {"mean": 0.9, "std": 0.05, "n_trials": 3}
    return {
        "mean_accuracy": 0.9,
        "per_subject": {"S1": {"mean": 0.9, "std": 0.02}, "S2": {"mean": 0.85, "std": 0.1}},
        "per_subject_adl": {"S1": {a: cell for a in ADLS}, "S2": {a: cell for a in ADLS}},
        "per_adl": {a: {"mean": 0.9, "std": 0.03} for a in ADLS},
        "paper": {"mean_accuracy": paper},
    }


def test_fig3a_has_a_chance_line_at_one_over_the_adls(tmp_path, figures):
    path = tmp_path / "fig3a.png"
    recognition.plot_adl(_recognition_result(0.925), path)
    fig = figures[-1]
    _check(fig, path, chance_axes=1)
    (line,) = _chance_artists(fig.axes[0])
    assert line.get_ydata()[0] == pytest.approx(50.0)  # two ADLs, in %
    assert "1/2 ADLs" in line.get_label()
    assert "error bars" in fig.axes[0].get_title()
    assert min(_legend_font_sizes(fig)) >= 10


def test_fig3b_draws_each_adls_chance_when_given(tmp_path, figures):
    path = tmp_path / "fig3b.png"
    recognition.plot_subtask(_recognition_result(0.917), path,
                             chance={"open_jar": 0.1, "drink_from_cup": 0.2})
    fig = figures[-1]
    _check(fig, path, chance_axes=1)
    (segments,) = _chance_artists(fig.axes[0])
    ys = sorted({round(float(seg[0][1]), 6) for seg in segments.get_segments()})
    assert ys == [10.0, 15.0, 20.0]  # the two ADLs and their mean (overall)
    assert "over ADLs" in fig.axes[0].get_title()  # what the overall error bars are


def test_fig3b_without_chance_and_both_panels(tmp_path, figures):
    recognition.plot_subtask(_recognition_result(0.917), tmp_path / "b.png")
    assert not _chance_artists(figures[-1].axes[0])
    path = tmp_path / "fig3.png"
    recognition.plot({"adl": _recognition_result(0.925), "subtask": _recognition_result(0.917)},
                     path, subtask_chance=0.125)
    _check(figures[-1], path, chance_axes=2)


# ------------------------------------------------------------------- Fig. 4a (a tiny run)
def test_fig4a_chance_is_the_most_frequent_baseline(tmp_path, figures, dataset):
    result = intent.run(dataset, alphas=(0.1,), errors=(0.1,))
    path = tmp_path / "fig4a.png"
    intent.plot(result, path)
    fig = figures[-1]
    _check(fig, path, chance_axes=2)
    segs = _chance_artists(fig.axes[0])[0].get_segments()
    base = result["per_model"]["most_frequent"]
    want = [base["per_adl"][a]["mean"] for a in result["adls"]] + [base["mean"]]
    assert [float(s[0][1]) for s in segs] == pytest.approx(want)
    assert "most frequent" in _chance_artists(fig.axes[0])[0].get_label()
    assert "std over subjects" in fig.axes[0].get_title()
    assert min(_legend_font_sizes(fig)) >= 10
    assert min(t.get_fontsize() for t in fig.axes[0].get_xticklabels()) >= 10
    # the legend sits outside both panels, so it covers no bar
    fig.canvas.draw()
    box = fig.legends[0].get_window_extent()
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent())


# ------------------------------------------------------------------- Fig. 4b (hand-made data)
def _integration_result() -> dict:
    def model(mean):
        return {"mean": mean, "per_adl": {a: {"mean": mean, "std": 0.04} for a in ADLS}}

    return {
        "adls": ADLS,
        "ideal": model(0.92), "integrated": model(0.82), "corrected": model(0.93),
        "loss": {"integrated": 0.099, "corrected": -0.004},
        "actuation": {"oracle_segmentation": {n: {"mean": 0.8} for n in
                                              ("ideal", "integrated", "corrected")},
                      "streaming": {"uncorrected": {"accuracy": 0.7},
                                    "corrected": {"accuracy": 0.05}}},
        "paper": {"integration_loss": 0.10},
    }


def test_fig4b_title_in_points_chance_legend_outside(tmp_path, figures):
    path = tmp_path / "fig4b.png"
    integration.plot(_integration_result(), path,
                     chance={"open_jar": 0.2, "drink_from_cup": 0.1, "mean": 0.15},
                     chance_label="chance: most frequent sub-task")
    fig = figures[-1]
    _check(fig, path, chance_axes=1)
    title = fig.axes[0].get_title()
    assert "loss 9.9 pts" in title and "loss -0.4 pts (above ideal)" in title
    assert "%" not in title and "error bars" in title
    segs = _chance_artists(fig.axes[0])[0].get_segments()
    assert [float(s[0][1]) for s in segs] == pytest.approx([0.2, 0.1, 0.15])
    assert all("\n" not in t.get_text() for t in fig.axes[0].get_xticklabels())
    fig.canvas.draw()
    box = fig.legends[0].get_window_extent()
    assert not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)
    assert isinstance(fig.axes[1].xaxis.get_major_formatter(), PercentFormatter)


def test_fig4b_without_chance(tmp_path, figures):
    path = tmp_path / "fig4b.png"
    integration.plot(_integration_result(), path)
    assert _is_png(path)
    assert not _chance_artists(figures[-1].axes[0])


# ------------------------------------------------------------------- Fig. 5 (a tiny run)
def test_fig5_chance_is_one_over_the_candidates(tmp_path, figures):
    profile = default_profile()
    result = capacity.run(profile, dims=(128, 256), n_seeds=2, variants=("naive", "two_pv"))
    path = tmp_path / "fig5.png"
    capacity.plot(result, path)
    fig = figures[-1]
    _check(fig, path, chance_axes=2)
    for ax in fig.axes:
        (line,) = _chance_artists(ax)
        assert line.get_ydata()[0] == pytest.approx(100 / result["n_candidates"])
        assert "std over 2 seeds" in ax.get_title()
    assert min(_legend_font_sizes(fig)) >= 10
    # no title runs past the figure's edge
    fig.canvas.draw()
    width = fig.bbox.width
    for ax in fig.axes:
        box = ax.title.get_window_extent()
        assert box.x0 >= -1 and box.x1 <= width + 1
