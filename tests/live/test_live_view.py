"""``--view``: what is sent to rerun (skipped without the optional extra)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

rr = pytest.importorskip("rerun", reason="--view needs the optional extra 'view' (rerun-sdk)")


def test_the_layout_shows_every_series_and_the_timelines():
    from shared_control.live._view import layout

    bp = layout()
    views = []

    def walk(c):
        for child in getattr(c, "contents", []) or []:
            walk(child)
        if hasattr(c, "origin"):
            views.append(str(c.origin))

    walk(bp.root_container)
    assert sorted(views) == sorted(["/emg", "/acc", "/confidence", "/safe", "/", "/hand"])


def test_a_session_is_written_to_an_rrd_file(tmp_path):
    from shared_control.control import Decision
    from shared_control.live._view import LiveView

    ctrl = SimpleNamespace(n_emg_channels_=59)
    view = LiveView(ctrl, save=tmp_path / "v.rrd", chunk_frames=4)
    for i in range(10):
        fr = SimpleNamespace(index=i, emg=np.full(59, 0.01 * i), acc=np.array([0.0, 0.0, 1.0]))
        d = Decision(frame=i, actuation="open_hand", safe=i < 3,
                     reason="warming_up" if i < 3 else "", adl="open_jar" if i >= 3 else None,
                     subtask="reach_jar" if i >= 3 else None, timestamp_s=0.05 * i)
        view.frame(fr, d, "no_contact", truth="open_jar reach_jar")
    view.close()
    assert (tmp_path / "v.rrd").stat().st_size > 1000
