"""The ``shared-control`` command end to end on a tiny configuration."""

import json

import pytest

from shared_control.cli import main

TINY = ["--dim", "512", "--n-kernels", "200", "--capacity-seeds", "1",
        "--capacity-dims", "256,512", "--no-sim"]


@pytest.mark.parametrize("cmd", ["demo", "evaluate", "generate", "fit", "run"])
def test_every_command_has_help(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    assert "usage: shared-control" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["demo", "--dim", "0"],
    ["demo", "--n-jobs", "0"],
    ["demo", "--capacity-dims", "12,x"],
    ["evaluate", "--data", "/no/such/file.h5"],
    ["frobnicate"],
])
def test_bad_usage_exits_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2


def test_bad_input_file_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "broken.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"garbage" * 50)
    code = main(["evaluate", "--data", str(bad), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert "broken.h5" in err and "Traceback" not in err


def test_profile_problems_are_reported_on_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nactuations = [1]\n')
    assert main(["generate", "--out", str(tmp_path / "x.h5"), "--profile", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "bad.toml" in err and "actuations[0]" in err and "safe_actuation" in err


def test_demo_writes_report_metrics_and_figures(tmp_path):
    out = tmp_path / "demo"
    code = main(["demo", "--out", str(out), "--n-subjects", "1", "--n-trials", "2", *TINY])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("fig3a_adl", "fig3b_subtask", "fig4a_intent", "fig5_capacity",
                "fig4b_integration"):
        assert key in metrics, key
        assert (out / f"{key}.png").stat().st_size > 1000
    assert 0.0 <= metrics["fig3a_adl"]["mean_accuracy"] <= 1.0
    report = (out / "report.md").read_text()
    assert "92.5%" in report and "98.4% / 97.9% / 100%" in report  # the paper's numbers
    assert "synthetic twin" in report
    assert (out / "report.html").read_text().startswith("<!DOCTYPE html>")


def test_generate_fit_and_replay(tmp_path, capsys):
    data = tmp_path / "twin.h5"
    assert main(["generate", "--out", str(data), "--n-subjects", "1", "--n-trials", "2"]) == 0
    model = tmp_path / "model"
    assert main(["fit", "--data", str(data), "--out", str(model), "--dim", "512",
                 "--n-kernels", "200"]) == 0
    assert (model / "manifest.json").exists()
    capsys.readouterr()
    assert main(["run", "--model", str(model), "--replay", str(data), "--every", "100"]) == 0
    out = capsys.readouterr().out
    assert "replaying S1/" in out and "fail-safe decisions" in out
    assert main(["run", "--model", str(model), "--replay", str(data), "--trial", "999"]) == 2
    assert main(["fit", "--data", str(data), "--out", str(model), "--subject", "S9"]) == 2
    # evaluate: the same evaluations on a dataset file, with its embedded profile
    report = tmp_path / "report"
    assert main(["evaluate", "--data", str(data), "--out", str(report), *TINY]) == 0
    metrics = json.loads((report / "metrics.json").read_text())
    assert metrics["config"]["source"] == str(data)
    assert metrics["dataset"]["n_trials"] == 12
    assert "synthetic twin of the paper's protocol" not in (report / "report.md").read_text()


def test_evaluate_refuses_too_few_trials_for_leave_one_out(tmp_path, capsys):
    data = tmp_path / "one.h5"
    assert main(["generate", "--out", str(data), "--n-subjects", "1", "--n-trials", "1"]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--data", str(data), "--out", str(tmp_path / "o"), *TINY]) == 2
    err = capsys.readouterr().err
    assert "one.h5" in err and "at least 2 trials" in err and "S1/open_jar (1)" in err
