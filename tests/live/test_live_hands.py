"""The hands of a live session (no LSL): the ROB0142 thread, the printer, ``--hand`` values."""

from __future__ import annotations

import io
import time

import pytest

from shared_control.control import Decision
from shared_control.hardware import Rob0142Emulator
from shared_control.live import NoHand, Rob0142Hand, make_hand


def _wait(cond, timeout_s=10.0):
    end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def test_rob0142_gets_the_newest_actuation_and_survives_a_silent_hand(tiny_profile):
    emu = Rob0142Emulator()
    port = emu.start()
    messages = []
    hand = Rob0142Hand(port, tiny_profile, period_s=0.05, on_error=messages.append)
    try:
        hand.send("spherical_grip", Decision(frame=0, actuation="spherical_grip", safe=False))
        assert _wait(lambda: hand.sent and hand.sent[-1][0] == 0)
        n_set = len(emu.commands("S"))
        emu.mute = True
        for i in range(1, 30):  # frames keep coming while the hand is silent
            hand.send("hold", Decision(frame=i, actuation="hold", safe=True))
        assert _wait(lambda: hand.errors > 0)
        assert any("does not answer" in m for m in messages)
        emu.mute = False
        hand.send("spherical_grip", Decision(frame=99, actuation="spherical_grip", safe=False))
        assert _wait(lambda: hand.sent and hand.sent[-1][0] == 99)
        assert any("answers again" in m for m in messages)
        assert len(emu.commands("S")) > n_set
    finally:
        hand.close()
        time.sleep(0.1)
        safe = hand.driver.safe_angles
        assert emu.commands("S")[-1].angles == tuple(safe)  # closed on the safe posture
        emu.stop()


def test_no_hand_prints_every_nth_decision():
    out = io.StringIO()
    hand = NoHand(out=out, every=2)
    for i in range(4):
        hand.send("hold", Decision(frame=i, actuation="hold", safe=i == 1, reason="warming_up",
                                   timestamp_s=i / 20))
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].split()[0] == "0" and "act=hold" in lines[1]


@pytest.mark.parametrize("spec", ["rob0142:", "robot", "sim:x"])
def test_unknown_hands_are_refused(spec, tiny_profile):
    with pytest.raises(ValueError, match="none, sim or rob0142:PORT"):
        make_hand(spec, tiny_profile, 0.05, "open_jar")


class _FakeViewer:
    def __init__(self):
        self.syncs = 0
        self.closed = False

    def is_running(self):
        return not self.closed

    def sync(self):
        self.syncs += 1

    def close(self):
        self.closed = True


def test_the_sim_hand_opens_a_window_only_with_a_display(monkeypatch):
    import mujoco.viewer

    from shared_control.live._hands import SimHand

    opened = []

    def launch(model, data):
        opened.append((model, data))
        return _FakeViewer()

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    hand = SimHand("open_jar")
    try:
        assert hand.window is None and not opened  # offscreen without a display
        hand.send("open_hand")
    finally:
        hand.close()
    monkeypatch.setenv("DISPLAY", ":0")
    hand = SimHand("open_jar")
    try:
        assert len(opened) == 1 and opened[0][0] is hand.env.unwrapped.model
        hand.send("power_grasp")
        hand.send("hold")
        assert hand.window.syncs == 2  # the window follows every frame
    finally:
        hand.close()
    assert hand.window.closed

    def broken(model, data):
        raise RuntimeError("no OpenGL")

    monkeypatch.setattr(mujoco.viewer, "launch_passive", broken)
    hand = SimHand("open_jar")  # a window that cannot open: offscreen, the hand still works
    try:
        assert hand.window is None
        hand.send("open_hand")
    finally:
        hand.close()
