"""``live`` and ``stream`` on the command line: what is refused before any stream is opened."""

from __future__ import annotations

import pytest

from shared_control.cli import main


def _last_line(capsys):
    return capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.parametrize("cmd", ["live", "stream"])
def test_help_has_an_example(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "example:" in out and f"shared-control {cmd}" in out


def test_an_unknown_hand_is_refused_by_the_parser(live_files, capsys):
    model, _ = live_files
    with pytest.raises(SystemExit) as exc:
        main(["live", "--model", str(model), "--emg", "e", "--acc", "a", "--hand", "robot"])
    assert exc.value.code == 2
    assert "none, sim or rob0142:PORT" in capsys.readouterr().err


def test_live_needs_both_streams(live_files, capsys):
    model, _ = live_files
    assert main(["live", "--model", str(model), "--emg", "e"]) == 2
    assert "--emg NAME and --acc NAME are required" in _last_line(capsys)


def test_an_existing_recording_is_kept_without_overwrite(live_files, tmp_path, capsys):
    model, _ = live_files
    (tmp_path / "rec.live.h5").write_bytes(b"keep")
    assert main(["live", "--model", str(model), "--emg", "e", "--acc", "a", "--record",
                 str(tmp_path / "rec.h5")]) == 2
    assert "exists; pass --overwrite" in _last_line(capsys)
    assert (tmp_path / "rec.live.h5").read_bytes() == b"keep"


def test_calibration_needs_a_force_stream(live_files, capsys):
    model, _ = live_files
    assert main(["live", "--model", str(model), "--calibrate-force"]) == 2
    assert "--calibrate-force needs --force" in _last_line(capsys)


def test_stream_refuses_a_trial_out_of_range(live_files, capsys):
    _, trial = live_files
    assert main(["stream", "--replay", str(trial), "--trial", "3"]) == 2
    assert "--trial 3 out of range" in _last_line(capsys)


def test_markers_need_a_recording_and_one_label_stream(live_files, tmp_path, capsys):
    model, _ = live_files
    base = ["live", "--model", str(model), "--emg", "e", "--acc", "a"]
    assert main([*base, "--markers", "m"]) == 2
    assert "--markers labels a recording: give --record FILE.h5" in _last_line(capsys)
    assert main([*base, "--markers", "m", "--truth", "t", "--record",
                 str(tmp_path / "r.h5")]) == 2
    assert "name different streams" in _last_line(capsys)
