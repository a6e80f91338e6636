"""``kill -9`` during ``sim --video``: the encoder stops with its parent, the next run cleans up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from shared_control import state
from shared_control.cli import main

_WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    from pathlib import Path
    from shared_control.sim.video import _writer

    w = _writer(Path(sys.argv[1]), 20.0)
    for i in range(20):
        w.append_data(np.full((64, 64, 3), 10 * i, np.uint8))
    print("writing", flush=True)
    time.sleep(120)
""")


def _encoders_of(path: Path) -> list[int]:
    """Pids of the processes whose command line names ``path`` (the ffmpeg encoder)."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
            except OSError:
                continue
            args = cmdline.split(b"\0")
            if os.path.basename(args[0]).startswith(b"ffmpeg") and os.fsencode(path) in args:
                pids.append(int(entry))
    return pids


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_the_encoder_ends_with_a_killed_parent(tmp_path):
    """ffmpeg reads its frames from a pipe: when the parent dies, the pipe ends and so does it."""
    pytest.importorskip("imageio_ffmpeg")
    video = tmp_path / state.temp_name("hand.mp4", "tmp.mp4")
    writer = subprocess.Popen([sys.executable, "-c", _WRITER, str(video)],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert writer.stdout.readline().strip() == "writing"
        assert _encoders_of(video), "no encoder found"
        os.kill(writer.pid, signal.SIGKILL)
        writer.wait(timeout=10)
        deadline = time.monotonic() + 15.0
        while _encoders_of(video) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _encoders_of(video) == [], "the encoder outlived its parent"
    finally:
        if writer.poll() is None:
            writer.kill()
        writer.stdout.close()


def test_sim_removes_the_videos_of_killed_runs(tmp_path, capsys):
    dead, alive = _dead_pid(), os.getppid()
    stale = tmp_path / f".hand.mp4.{dead}.0123abcd.tmp.mp4"
    running = tmp_path / f".hand.mp4.{alive}.0123abcd.tmp.mp4"
    other = tmp_path / f".other.mp4.{dead}.0123abcd.tmp.mp4"
    for p in (stale, running, other):
        p.write_bytes(b"partial video")
    model = tmp_path / "no-model"
    model.mkdir()
    replay = tmp_path / "replay.h5"
    replay.write_bytes(b"")
    # the run fails on the (empty) model after the clean-up: that is all this test needs
    assert main(["sim", "--model", str(model), "--replay", str(replay), "--trial", "0",
                 "--video", str(tmp_path / "hand.mp4")]) == 2
    assert "no-model" in capsys.readouterr().err
    assert not stale.exists()
    assert running.exists() and other.exists()  # a live run's, and another video's
