"""Recording a session: both files load after kill -9 and after a clean close."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from shared_control.control import Decision
from shared_control.data import Dataset
from shared_control.errors import DataFormatError, OutputExistsError
from shared_control.live import Frame, Recorder, load_recording, sidecar_path

WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    from shared_control.control import Decision
    from shared_control.live import Frame, Recorder
    rec = Recorder(sys.argv[1], 4, 20.0, {"emg": (4, {"name": "e"})}, {"test": True},
                   flush_every_s=0.2)
    i = 0
    while True:
        emg = np.full(4, 0.1 + i)
        fr = Frame(i, emg, np.zeros(3), "touch", None, 100.0 + i / 20, 0.0, 1)
        rec.add_samples("emg", emg[None, :], np.array([100.0 + i / 20]))
        d = Decision(frame=i, actuation="hold", safe=i < 5, reason="warming_up" * (i < 5),
                     adl="open_jar" if i >= 5 else None, force_state="touch",
                     timestamp_s=i / 20, confidence=0.5)
        rec.add_frame(fr, emg, np.zeros(3), "touch", i / 20, d)
        rec.maybe_flush()
        if i % 10 == 0:
            print(i, flush=True)
        i += 1
        time.sleep(0.005)
""")


def _frame(i, emg):
    return Frame(i, emg, np.zeros(3), "touch", None, 10.0 + i / 20, 0.0, 1)


def test_both_files_load_after_kill_9(tmp_path):
    path = tmp_path / "rec.h5"
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE,
                         text=True)
    try:
        seen = 0
        while seen < 150:
            seen = int(p.stdout.readline())
    finally:
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
    ds = Dataset.load(path)  # no checksums yet: the writer never closed it
    t = ds.trials[0]
    assert t.n_frames > 100 and t.adl == "unlabelled"
    np.testing.assert_array_equal(t.emg[:, 0], 0.1 + np.arange(t.n_frames))
    rec = load_recording(path)
    assert len(rec.decisions) == len(rec.frames["index"]) >= t.n_frames - 10
    assert rec.decisions[3].adl is None and rec.decisions[7].adl == "open_jar"
    assert rec.decisions[7].timestamp_s == 7 / 20


def test_a_clean_close_adds_checksums_holds_bad_frames_and_labels_validly(tmp_path,
                                                                          tiny_profile):
    path = tmp_path / "rec.h5"
    subtasks = tiny_profile.subtasks("open_jar")
    rec = Recorder(path, 4, 20.0, {}, {"x": 1}, adl="open_jar", subtasks=subtasks)
    decided = [None, subtasks[1], subtasks[1], "not_a_subtask", subtasks[2], subtasks[2]]
    for i in range(6):
        emg = np.full(4, np.nan) if i == 3 else np.full(4, float(i + 1))
        d = Decision(frame=i, actuation="hold", safe=i == 3, reason="nan_emg" * (i == 3),
                     force_state="no_contact", timestamp_s=i / 20, subtask=decided[i])
        rec.add_frame(_frame(i, emg), emg, np.zeros(3), "no_contact", i / 20, d)
    rec.close()
    with h5py.File(path, "r") as f:
        assert "sha256" in f.attrs
    t = Dataset.load(path).trials[0]
    np.testing.assert_array_equal(t.emg[:, 0], [1, 2, 3, 3, 5, 6])  # frame 3 held
    t.validate_against(tiny_profile)  # what `run --replay` checks
    assert list(t.subtask) == [subtasks[0], subtasks[1], subtasks[1], subtasks[1], subtasks[2],
                               subtasks[2]]
    assert list(t.segment) == [0, 1, 1, 1, 2, 2]
    live = load_recording(sidecar_path(path))
    assert np.isnan(live.frames["emg"][3]).all()  # the sidecar has it as stepped
    assert [d.reason for d in live.decisions] == ["", "", "", "nan_emg", "", ""]


def test_existing_recordings_are_not_replaced_without_overwrite(tmp_path):
    path = tmp_path / "rec.h5"
    sidecar_path(path).write_bytes(b"x")
    with pytest.raises(OutputExistsError, match="exists"):
        Recorder(path, 4, 20.0, {}, {})
    Recorder(path, 4, 20.0, {}, {}, overwrite=True).close()
    assert len(Dataset.load(path)) == 0


def test_a_file_that_is_not_a_live_recording_is_refused(tmp_path):
    bad = tmp_path / "x.live.h5"
    with h5py.File(bad, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(DataFormatError, match="not a live recording"):
        load_recording(bad)
    (tmp_path / "y.live.h5").write_bytes(b"garbage" * 10)
    with pytest.raises(DataFormatError, match=r"y\.live\.h5"):
        load_recording(tmp_path / "y.live.h5")
