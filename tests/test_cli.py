"""The ``shared-control`` command: conventions, honest exits, outputs, report, progress.

Small on purpose: one twin of 2 subjects x 3 trials of 2 ADLs, one model (D=1024, 168 kernels)
fitted once per module.
"""

from __future__ import annotations

import errno
import io
import json
import re

import numpy as np
import pytest

from shared_control import __version__
from shared_control.cli import main
from shared_control.cli._common import LIMITS

ADLS = "open_jar,drink_from_cup"
TINY = ["--dim", "512", "--n-kernels", "168", "--capacity-seeds", "1",
        "--capacity-dims", "256,512", "--no-sim"]
MODEL = ["--dim", "1024", "--n-kernels", "168"]
COMMANDS = ["demo", "evaluate", "generate", "fit", "adapt", "run", "sim", "info"]


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    path = tmp_path_factory.mktemp("twin") / "twin.h5"
    assert main(["generate", "--out", str(path), "--n-subjects", "2", "--n-trials", "3",
                 "--adls", ADLS]) == 0
    return path


@pytest.fixture(scope="module")
def model(twin, tmp_path_factory):
    out = tmp_path_factory.mktemp("model") / "S1"
    assert main(["fit", "--data", str(twin), "--subject", "S1", "--trials", "0,1",
                 "--out", str(out), *MODEL]) == 0
    return out


def _dataset(path):
    from shared_control.data import Dataset

    return Dataset.load(path)


def _trial(t, **change):
    """A copy of trial ``t`` with some fields replaced."""
    from shared_control.data import Trial

    kw = {k: getattr(t, k) for k in ("subject", "adl", "trial", "emg", "acc", "subtask",
                                     "segment", "force_state", "last_rep", "frame_rate_hz")}
    kw.update(change)
    return Trial(**kw)


def _save(tmp_path, name, trials, profile=None):
    from shared_control.data import Dataset

    path = tmp_path / name
    Dataset(trials, profile=profile).save(path)
    return path


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    return err.splitlines()[-1]


# --------------------------------------------------------------------------- conventions
@pytest.mark.parametrize("cmd", COMMANDS)
def test_every_help_shows_defaults_and_an_example(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: shared-control" in out
    assert f"example:\n  shared-control {cmd}" in out
    assert "--debug" in out
    if cmd in ("demo", "evaluate", "fit", "run"):
        assert "(default: " in out


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"shared-control {__version__}"


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_anywhere_prints_the_traceback_of_an_internal_error(where, twin, monkeypatch,
                                                                  capsys):
    from shared_control import cli

    def boom(args):
        raise RuntimeError("a bug")

    monkeypatch.setitem(cli._COMMANDS, "info", boom)
    argv = ["info", str(twin)]
    argv = ["--debug", *argv] if where == "before" else [*argv, "--debug"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "internal error: RuntimeError: a bug" in err
    assert main(["info", str(twin)]) == 1
    assert "Traceback" not in capsys.readouterr().err


# ------------------------------------------------------------------------- option ranges
@pytest.mark.parametrize("argv, option", [
    (["demo", "--dim", "1"], "--dim"),
    (["demo", "--dim", "63"], "--dim"),
    (["demo", "--dim", str(10**9)], "--dim"),
    (["demo", "--n-kernels", "1"], "--n-kernels"),
    (["demo", "--n-kernels", str(10**9)], "--n-kernels"),
    (["demo", "--seed", "-1"], "--seed"),
    (["fit", "--data", "x", "--out", "y", "--seed", str(2**40)], "--seed"),
    (["demo", "--n-subjects", "1e8"], "--n-subjects"),
    (["demo", "--n-subjects", "100000000"], "--n-subjects"),
    (["demo", "--n-jobs", "0"], "--n-jobs"),
    (["demo", "--capacity-dims", "12,x"], "--capacity-dims"),
    (["demo", "--capacity-dims", "64,10000000"], "--capacity-dims"),
    (["generate", "--out", "x.h5", "--n-channels", "65"], "--n-channels"),
    (["run", "--model", ".", "--replay", "x", "--every", "0"], "--every"),
    (["evaluate", "--data", "/no/such/file.h5", "--out", "o"], "--data"),
    (["frobnicate"], "frobnicate"),
])
def test_bad_option_values_exit_2_naming_the_option(argv, option, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert option in capsys.readouterr().err


def test_unknown_adl_exits_2(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "x.h5"), "--adls", "open_jar,juggle"]) == 2
    assert "'juggle' is not an ADL of profile 'paper'" in _err_line(capsys)


def test_limits_are_documented_in_help(capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    lo, hi = LIMITS["dim"]
    assert f"{lo} to {hi:,}" in out


# -------------------------------------------------------------------------- output paths
def test_outputs_are_refused_before_any_work(twin, tmp_path, capsys):
    report = tmp_path / "report"
    report.mkdir()
    (report / "notes.txt").write_text("mine")
    assert main(["evaluate", "--data", str(twin), "--out", str(report), *TINY]) == 2
    assert "is not empty; pass --force" in _err_line(capsys)
    (report / "report.html").symlink_to(tmp_path / "elsewhere.html")
    assert main(["evaluate", "--data", str(twin), "--out", str(report), "--force", *TINY]) == 2
    assert "report.html: is a symbolic link" in _err_line(capsys)
    assert not (tmp_path / "elsewhere.html").exists()

    assert main(["generate", "--out", str(twin), "--n-subjects", "1", "--n-trials", "1"]) == 2
    assert f"{twin}: exists; pass --force" in _err_line(capsys)

    user = tmp_path / "user"
    user.mkdir()
    (user / "controller.json").write_text("{}")
    for force in ([], ["--force"]):
        assert main(["fit", "--data", str(twin), "--out", str(user), *force, *MODEL]) == 2
        assert "folder of other files" in _err_line(capsys)
    assert (user / "controller.json").read_text() == "{}"

    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["fit", "--data", str(twin), "--out", str(afile), *MODEL]) == 2
    assert "not a folder" in _err_line(capsys)
    assert main(["fit", "--data", str(twin), "--out", str(afile / "m"), *MODEL]) == 2
    assert "afile" in _err_line(capsys)
    assert main(["generate", "--out", "/proc/twin.h5", "--n-trials", "1"]) == 2
    assert "/proc" in _err_line(capsys)
    assert main(["demo", "--out", "/proc/self/report", *TINY]) == 2
    assert "kernel file system" in _err_line(capsys)


def test_saved_model_is_replaced_only_with_force(model, twin, capsys):
    assert main(["fit", "--data", str(twin), "--out", str(model), *MODEL]) == 2
    line = _err_line(capsys)
    assert "holds a saved model" in line and "--force" in line


def test_read_only_output_exits_2_naming_it(twin, tmp_path, monkeypatch, capsys):
    import tempfile

    ro = tmp_path / "ro"
    ro.mkdir()

    def refuse(*a, dir=None, **k):
        raise PermissionError(errno.EACCES, "Permission denied", str(dir))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    assert main(["generate", "--out", str(ro / "x.h5"), "--n-trials", "1"]) == 2
    line = _err_line(capsys)
    assert "x.h5" in line and "not writable" in line


def test_full_disk_exits_2(tmp_path, monkeypatch, capsys):
    from shared_control.data import Dataset

    def full(self, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(Dataset, "save", full)
    out = tmp_path / "x.h5"
    assert main(["generate", "--out", str(out), "--n-subjects", "1", "--n-trials", "1",
                 "--adls", "drink_from_cup"]) == 2
    line = _err_line(capsys)
    assert "no space left on device" in line and "x.h5" in line


def test_generate_follows_the_umask_and_replaces_with_force(tmp_path):
    import os

    out = tmp_path / "one.h5"
    argv = ["generate", "--out", str(out), "--n-subjects", "1", "--n-trials", "1",
            "--adls", "drink_from_cup"]
    old = os.umask(0o022)
    try:
        assert main(argv) == 0
        assert out.stat().st_mode & 0o777 == 0o644
        assert main([*argv, "--force"]) == 0
    finally:
        os.umask(old)


# ----------------------------------------------------------------------- input problems
def test_bad_input_file_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "broken.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"garbage" * 50)
    assert main(["evaluate", "--data", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "broken.h5" in err and "Traceback" not in err


def test_profile_problems_are_reported_on_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nactuations = [1]\n')
    assert main(["generate", "--out", str(tmp_path / "x.h5"), "--profile", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "bad.toml" in err and "actuations[0]" in err


@pytest.mark.parametrize("problem, message", [
    ("short", "needs at least 100 frames"),
    ("acc2", "2 axes"),
    ("mixed", "different EMG channel counts: 59 channels"),
    ("rates", "different frame rates"),
])
def test_fit_refuses_data_the_models_cannot_use(problem, message, twin, tmp_path, capsys):
    ds = _dataset(twin).select(subject="S1")
    ts = list(ds.trials)
    if problem == "short":
        t = ts[0]
        ts[0] = _trial(t, **{k: getattr(t, k)[:80] for k in ("emg", "acc", "subtask", "segment",
                                                           "force_state", "last_rep")})
    elif problem == "acc2":
        ts[1] = _trial(ts[1], acc=ts[1].acc[:, :2])
    elif problem == "mixed":
        ts[2] = _trial(ts[2], emg=np.hstack([ts[2].emg, ts[2].emg[:, :5]]))
    else:
        ts[2] = _trial(ts[2], frame_rate_hz=10.0)
    path = _save(tmp_path, f"{problem}.h5", ts, ds.profile)
    assert main(["fit", "--data", str(path), "--out", str(tmp_path / "m"), *MODEL]) == 2
    line = _err_line(capsys)
    assert message in line and f"{problem}.h5" in line
    if problem == "short":
        assert "80 frames" in line and "S1/open_jar/0" in line


def test_emg_only_data_is_warned_about(twin, tmp_path, monkeypatch, capsys):
    from shared_control.control import SharedController
    from shared_control.experiments import pipeline

    ds = _dataset(twin).select(subject="S1", adl="open_jar")
    ts = [_trial(t, acc=np.zeros_like(t.acc)) for t in ds.trials]
    kinds = {w["kind"] for w in pipeline.data_warnings(type(ds)(ts, profile=ds.profile))}
    assert {"one_adl", "constant_acc"} <= kinds
    path = _save(tmp_path, "emg_only.h5", ts, ds.profile)

    def stop(self, dataset, progress=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(SharedController, "fit", stop)
    assert main(["fit", "--data", str(path), "--out", str(tmp_path / "m"), *MODEL]) == 130
    err = capsys.readouterr().err
    assert "warning: The data holds one ADL" in err
    assert "warning: The accelerometer is constant in every trial" in err


# --------------------------------------------------------------------------- fit, info, run
def test_info_refuses_what_is_neither_a_dataset_nor_a_model(tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    (tmp_path / "notes.txt").write_text("hello")
    assert main(["info", str(tmp_path / "folder")]) == 2
    assert "not a saved shared-control state" in _err_line(capsys)
    assert main(["info", str(tmp_path / "notes.txt")]) == 2
    assert "notes.txt" in _err_line(capsys)


def test_info_lists_a_dataset(twin, capsys):
    assert main(["info", str(twin)]) == 0
    out = capsys.readouterr().out
    assert "12 trials" in out and "subjects: S1, S2" in out
    assert "open_jar (6 trials)" in out and "drink_from_cup (6 trials)" in out
    first = _dataset(twin).trials[0]
    assert re.search(rf"\s0\s+S1\s+open_jar\s+0\s+{first.n_frames}\s", out)


def test_info_shows_the_provenance_of_a_model(model, twin, capsys):
    import hashlib

    assert main(["info", str(model)]) == 0
    out = capsys.readouterr().out
    assert "saved SharedController" in out and "EMG channels: 59" in out
    assert f"package_version: {__version__}" in out
    assert hashlib.sha256(twin.read_bytes()).hexdigest() in out
    assert "trials (4): S1/open_jar/0, S1/open_jar/1, S1/drink_from_cup/0" in out
    assert "created_utc: 20" in out and "dim=1024" in out


def test_run_shows_layers_and_truth_and_warns_about_training_trials(model, twin, capsys):
    assert main(["run", "--model", str(model), "--replay", str(twin), "--trial", "0",
                 "--every", "500"]) == 0
    cap = capsys.readouterr()
    assert "S1/open_jar/0 was in the training set" in cap.err
    line = cap.out.splitlines()[2]
    assert re.search(r"adl=\S+\(\d\.\d\d\) last=\S+\(\d\.\d\d\) now=\S+\(\d\.\d\d\) "
                     r"act=\S+\(\d\.\d\d\) \| true now=\S+ act=\S+", line), line
    assert "actuation equal to the true one on" in cap.out
    # S1/open_jar/2 (index 2) was held out
    assert main(["run", "--model", str(model), "--replay", str(twin), "--trial", "2",
                 "--every", "5000"]) == 0
    assert "training set" not in capsys.readouterr().err
    assert main(["run", "--model", str(model), "--replay", str(twin), "--trial", "999"]) == 2
    assert "out of range" in _err_line(capsys)


def test_run_refuses_a_replay_file_the_model_cannot_read(model, twin, tmp_path, capsys):
    from shared_control.data import Profile

    ds = _dataset(twin)
    t = ds.trials[2]
    wide = _save(tmp_path, "wide.h5", [_trial(t, emg=np.hstack([t.emg, t.emg[:, :5]]))],
                 ds.profile)
    assert main(["run", "--model", str(model), "--replay", str(wide)]) == 2
    line = _err_line(capsys)
    assert "64 EMG channels" in line and "fitted on 59" in line

    slow = _save(tmp_path, "slow.h5", [_trial(t, frame_rate_hz=1.0)], ds.profile)
    assert main(["run", "--model", str(model), "--replay", str(slow)]) == 2
    line = _err_line(capsys)
    assert "1 Hz" in line and "expects 20 Hz" in line

    first = str(t.subtask[0])
    other = Profile.from_dict(json.loads(json.dumps(ds.profile.to_dict() | {"name": "other"})
                                         .replace(f'"{first}"', f'"{first}_x"')))
    renamed = _trial(t, subtask=np.char.replace(t.subtask.astype(str), first, f"{first}_x"))
    foreign = _save(tmp_path, "foreign.h5", [renamed], other)
    assert main(["run", "--model", str(model), "--replay", str(foreign)]) == 2
    line = _err_line(capsys)
    assert "does not match the model's profile 'paper'" in line and f"{first}_x" in line


def test_fit_refuses_an_unknown_subject_or_trial(twin, tmp_path, capsys):
    out = str(tmp_path / "m")
    assert main(["fit", "--data", str(twin), "--out", out, "--subject", "S9"]) == 2
    assert "S9" in _err_line(capsys)
    assert main(["fit", "--data", str(twin), "--out", out, "--trials", "7"]) == 2
    assert "no trial number 7" in _err_line(capsys)


def test_adapt_recalibrates_and_records_the_session(model, twin, tmp_path, capsys):
    from shared_control.recognition import ADLRecognizer

    if not hasattr(ADLRecognizer, "adapt"):
        pytest.skip("ADLRecognizer.adapt (behind SharedController.adapt) is not there yet")
    session = _save(tmp_path, "today.h5", [_dataset(twin).trials[2]], _dataset(twin).profile)
    out = tmp_path / "today"
    assert main(["adapt", "--model", str(model), "--data", str(session), "--out", str(out)]) == 0
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "adaptation 1:" in text and "today.h5" in text
    assert main(["adapt", "--model", str(model), "--data", str(session), "--out", str(out)]) == 2
    assert "holds a saved model" in _err_line(capsys)
    assert main(["adapt", "--model", str(model), "--data", str(session), "--out",
                 str(tmp_path / "x"), "--weight", "0"]) == 2
    assert "--weight" in _err_line(capsys)


def test_sim_writes_a_video_of_the_fitted_controller(model, twin, tmp_path, capsys):
    import imageio.v3 as iio

    video = tmp_path / "hand.gif"
    assert main(["sim", "--model", str(model), "--replay", str(twin), "--trial", "2",
                 "--max-frames", "12", "--video", str(video)]) == 0
    assert "wrote" in capsys.readouterr().out
    frames = iio.imread(video, index=None)
    assert frames.shape[0] == 12 and frames.ndim == 4
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries
    assert main(["sim", "--model", str(model), "--replay", str(twin), "--video",
                 str(video)]) == 2
    assert "exists; pass --force" in _err_line(capsys)
    assert main(["sim", "--model", str(model), "--replay", str(twin), "--video",
                 str(tmp_path / "hand.avi")]) == 2


# ------------------------------------------------------------------ evaluations and report
def test_demo_writes_a_self_contained_report_in_the_papers_order(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--n-subjects", "1", "--n-trials", "2",
                 "--adls", ADLS, "--no-sweep", *TINY]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert "difficulty_sweep" not in metrics
    for key in ("fig3a_adl", "fig3b_subtask", "fig4a_intent", "fig4b_integration",
                "fig5_capacity", "streaming"):
        assert (out / f"{key}.png").stat().st_size > 1000
        assert f"{key}.png" in metrics["figures"]
    assert metrics["chance"]["fig3a_adl"] == 0.5
    page = (out / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert page.count("src='data:image/png;base64,") == 6 and "src='fig" not in page
    heads = re.findall(r"<h2[^>]*>([^<]+)</h2>", page)
    order = [next(i for i, h in enumerate(heads) if h.startswith(p))
             for p in ("Summary", "Fig. 3a", "Fig. 3b", "Fig. 4a", "Fig. 4b", "Fig. 5",
                       "Beyond the paper", "Closed loop")[:-1]]
    assert order == sorted(order)
    assert "class='warning'" in page and "Too few trials" in page  # 2 trials per ADL
    assert "One subject" in page
    assert "<td class='sub1'>" in page  # indented sub-rows keep their indent
    assert "<nav><strong>Contents:</strong> <a href='#summary'>" in page
    assert "error bars" in page.lower() and "Chance" in page
    md = (out / "report.md").read_text()
    assert "92.5%" in md and "98.4% / 97.9% / 100%" in md and "synthetic twin" in md
    assert "&emsp;" in md and "> **Warning.**" in md
    # a second run into the same folder needs --force
    assert main(["demo", "--out", str(out), *TINY]) == 2


def test_evaluate_refuses_too_few_trials_for_leave_one_out(tmp_path, capsys):
    # evaluate on a file is run by the getting-started test
    one = tmp_path / "one.h5"
    assert main(["generate", "--out", str(one), "--n-subjects", "1", "--n-trials", "1",
                 "--adls", ADLS]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--data", str(one), "--out", str(tmp_path / "o"), *TINY]) == 2
    err = capsys.readouterr().err
    assert "one.h5" in err and "at least 2 trials" in err and "S1/open_jar (1)" in err


def test_a_failing_stage_keeps_a_partial_report_and_exits_1(tmp_path, monkeypatch, capsys):
    from shared_control.experiments import intent

    def bug(*a, **k):
        raise RuntimeError("a bug in Fig. 4a")

    monkeypatch.setattr(intent, "run", bug)
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--n-subjects", "1", "--n-trials", "2",
                 "--adls", "drink_from_cup", *TINY]) == 1
    assert "internal error: RuntimeError: a bug in Fig. 4a" in capsys.readouterr().err
    page = (out / "report.html").read_text()
    assert "Skipped: failed: RuntimeError: a bug in Fig. 4a" in page
    assert page.count("data:image/png;base64,") == 2  # Figs. 3a and 3b were kept
    assert "fig4b_integration" not in json.loads((out / "metrics.json").read_text())


def test_n_kernels_reaches_the_closed_loop(monkeypatch):
    from shared_control.experiments import closed_loop, pipeline

    seen = {}
    monkeypatch.setattr(closed_loop, "run", lambda *a, **k: seen.update(k) or {})
    cfg = pipeline.Config(n_kernels=252, dim=512)
    stages = pipeline._stages(None, None, cfg)
    dict((k, run) for k, _, run, _ in stages)["closed_loop"]()
    assert seen["n_kernels"] == 252 and seen["dim"] == 512
    assert seen["subjects"] == 1  # no dataset with a held-out subject: the first user


def test_the_report_plays_a_held_out_user_in_the_closed_loop(monkeypatch):
    from types import SimpleNamespace

    from shared_control.experiments import closed_loop, pipeline

    seen = {}
    monkeypatch.setattr(closed_loop, "run", lambda *a, **k: seen.update(k) or {})
    stages = pipeline._stages(SimpleNamespace(subjects=["S1", "S2", "S3", "S4"]), None,
                              pipeline.Config(n_kernels=252, dim=512))
    dict((k, run) for k, _, run, _ in stages)["closed_loop"]()
    assert seen["subjects"] == ["S3"]


# -------------------------------------------------------------------------------- progress
def test_plain_progress_has_timestamped_fold_lines_with_time_left():
    from joblib import Parallel, delayed
    from rich.console import Console

    from shared_control.experiments.progress import StageProgress

    buf = io.StringIO()
    console = Console(file=buf, width=200)
    assert not console.is_terminal
    with StageProgress(console, 1, interval_s=0.0) as p, p.stage("Fig. 3a: ADL"):
        assert Parallel(n_jobs=1)(delayed(abs)(-i) for i in range(3)) == [0, 1, 2]
    lines = buf.getvalue().splitlines()
    stamp = r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d  \[1/1\] Fig\. 3a: ADL: "
    assert re.match(stamp + "started$", lines[0])
    assert re.match(stamp + r"fold 1/3, \d+ s elapsed, about \d+ s left$", lines[1])
    assert re.match(stamp + r"fold 3/3, \d+ s elapsed$", lines[3])
    assert re.match(stamp + r"done in \d+ s$", lines[4])
    # the patch is gone after the stage
    assert Parallel.__call__.__module__.startswith("joblib")


# ------------------------------------------------------------------------ getting started
def _snippets(text: str) -> list[tuple[str, str]]:
    return re.findall(r"^```(python|sh)\n(.*?)^```", text, flags=re.S | re.M)


def test_getting_started_snippets_run_as_pasted(tmp_path, monkeypatch, capsys):
    """Every ``python`` block of docs/getting-started.md runs in order in one namespace, and
    every ``shared-control`` line of its ``sh`` blocks exits 0, in an empty folder (the
    untagged install block, ``make ...``, is what CI itself runs)."""
    import shlex
    from pathlib import Path

    page = Path(__file__).resolve().parents[1] / "docs" / "getting-started.md"
    blocks = _snippets(page.read_text(encoding="utf-8"))
    assert [k for k, _ in blocks].count("python") >= 4 and [k for k, _ in blocks].count("sh") >= 3
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__getting_started__"}
    for kind, code in blocks:
        if kind == "python":
            exec(compile(code, str(page), "exec"), namespace)  # our own docs
            continue
        for line in code.splitlines():
            argv = shlex.split(line, comments=True)
            if argv:
                assert argv[0] == "shared-control", line
                assert main(argv[1:]) == 0, line
    out = capsys.readouterr().out
    assert "(60, 59)" in out and "ADL accuracy" in out
    metrics = json.loads((tmp_path / "my-report" / "metrics.json").read_text())
    assert metrics["config"]["source"] == "my_recordings.h5"
    assert metrics["dataset"]["n_trials"] == 6
    assert "synthetic twin of the paper's protocol" not in (
        tmp_path / "my-report" / "report.md").read_text()
    assert (tmp_path / "models" / "p01" / "manifest.json").exists()


def test_plain_progress_shows_a_stage_without_folds_is_alive():
    import time

    from rich.console import Console

    from shared_control.experiments.progress import StageProgress

    buf = io.StringIO()
    with StageProgress(Console(file=buf, width=200), 1, interval_s=0.2) as p, p.stage("Fig. 4b"):
        time.sleep(0.7)
    assert re.search(r"\[1/1\] Fig\. 4b: \d+ s elapsed$", buf.getvalue(), flags=re.M)


# ------------------------------------------------------------- fit: refused before the work
@pytest.fixture
def no_fit(monkeypatch):
    """Make any fit an internal error (exit 1): a refusal must come before the work."""
    from shared_control.control import SharedController

    def fit(self, *a, **k):
        raise AssertionError("the fit ran")

    monkeypatch.setattr(SharedController, "fit", fit)


def test_fit_refuses_the_root_folder_and_a_huge_provenance_before_fitting(
        twin, tmp_path, no_fit, monkeypatch, capsys):
    import shared_control.cli.fit as fit_cmd
    from shared_control.data import Dataset

    assert main(["fit", "--data", str(twin), "--out", "/", *MODEL]) == 2
    assert "/: is the root folder" in _err_line(capsys)
    # A subject name of 10 MB (an HDF5 attribute cannot hold it: read from any other source),
    # recorded in the provenance (subjects, --subject, every trial id): past its 1 MiB cap.
    ds = _dataset(twin).select(subject="S1")
    name = "p" * 10_000_000
    long = Dataset([_trial(t, subject=name) for t in ds.trials], profile=ds.profile)
    monkeypatch.setattr(fit_cmd, "dataset_and_profile", lambda data, prof: (long, ds.profile))
    assert main(["fit", "--data", str(twin), "--subject", name, "--out", str(tmp_path / "m"),
                 *MODEL]) == 2
    line = _err_line(capsys)
    assert "provenance record would be" in line and "the cap of 1048576" in line
    assert len(line) < 400 and not (tmp_path / "m").exists()
    assert main(["fit", "--data", str(twin), "--subject", "q" * 10_000,
                 "--out", str(tmp_path / "m"), *MODEL]) == 2
    assert "(10000 characters)" in (line := _err_line(capsys)) and len(line) < 400


def test_fit_holds_an_absurd_training_sample_and_warns_on_one_line(twin, tmp_path, capsys):
    ds = _dataset(twin).select(subject="S1", trials=[0, 1])
    ts = list(ds.trials)
    emg = np.array(ts[0].emg)
    emg[5, 0] = 1e300
    ts[0] = _trial(ts[0], emg=emg)
    path = _save(tmp_path, "spike.h5", ts, ds.profile)
    assert main(["fit", "--data", str(path), "--out", str(tmp_path / "m"), *MODEL]) == 0
    err = capsys.readouterr().err
    assert "RuntimeWarning" not in err and "Traceback" not in err
    held = [x for x in err.splitlines() if "last plausible frame" in x]
    assert len(held) == 1 and held[0].startswith("warning: trial S1/open_jar/0:")
    assert "frame 5;" in held[0]


def test_fit_takes_the_folder_lock_before_fitting(twin, tmp_path, no_fit, capsys):
    import threading

    from shared_control.state._atomic import dir_lock

    # a lock planted as a symbolic link beside --out: refused at once, never followed
    target = tmp_path / "elsewhere"
    target.write_text("mine")
    (tmp_path / ".m.lock").symlink_to(target)
    assert main(["fit", "--data", str(twin), "--out", str(tmp_path / "m"), *MODEL]) == 2
    assert ".m.lock: is a symbolic link" in _err_line(capsys)
    assert target.read_text() == "mine"
    # another run holds the lock (here a thread of ours): the second fit is refused at once
    taken, release = threading.Event(), threading.Event()

    def other_run():
        with dir_lock(tmp_path, "n"):
            taken.set()
            release.wait(30)

    th = threading.Thread(target=other_run)
    th.start()
    try:
        assert taken.wait(30)
        assert main(["fit", "--data", str(twin), "--out", str(tmp_path / "n"), *MODEL]) == 2
        assert "another run is writing this model folder now" in _err_line(capsys)
    finally:
        release.set()
        th.join()
