"""A source's clock offset is followed through a session (no LSL: a fake inlet)."""

from __future__ import annotations

import numpy as np

from shared_control.live import _lsl


class _Inlet:
    def __init__(self, offsets):
        self.offsets = list(offsets)
        self.calls = 0

    def time_correction(self, timeout):
        self.calls += 1
        v = self.offsets.pop(0)
        if isinstance(v, Exception):
            raise v
        return v

    def pull_chunk(self, timeout, max_samples, dest_obj=None):
        if dest_obj is not None:
            dest_obj[:1] = 1.0
            return None, [100.0]
        return [["reach"]], [100.0]


def test_the_offset_is_read_again_and_a_wild_or_failed_reading_is_ignored(monkeypatch):
    desc = _lsl.StreamDescription(name="e", type="EMG", n_channels=2, rate_hz=20.0,
                                  channel_format="float32", source_id="", hostname="",
                                  unit="", content="")
    inlet = _Inlet([0.010, 7.0, TimeoutError("slow"), 0.012])
    s = _lsl.InputStream("emg", "--emg", inlet, desc, offset_s=0.008)
    clock = [0.0]
    monkeypatch.setattr(_lsl.time, "perf_counter", lambda: clock[0])
    s._synced_s = 0.0
    _, t = s.pull()
    assert inlet.calls == 0 and np.allclose(t, 100.008)  # too soon: the opening offset
    seen = []
    for _ in range(4):
        clock[0] += _lsl.RESYNC_S
        _, t = s.pull()
        seen.append(float(t[0]))
    # 0.010 taken; 7.0 s is not a drift (ignored); a failed reading keeps the last; 0.012 taken
    assert np.allclose(seen, [100.010, 100.010, 100.010, 100.012])
    m = _lsl.MarkerStream("--markers", _Inlet([0.02]), desc, offset_s=0.0)
    m._synced_s = -_lsl.RESYNC_S
    assert m.pull() == [("reach", 100.02)]
