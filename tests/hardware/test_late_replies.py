"""A hand that answers late (issue 15): replies must be matched to their command.

A busy microcontroller or a USB hub can deliver a reply 0.25-0.45 s after its command, later
than the driver's timeout.  The driver then resends, and the late reply of the first attempt
arrives while it waits for a later command.  Before protocol 2 the driver took any ``S`` reply
as the reply to its current ``S``, so a late reply to an earlier command became ``targets``
and ``hold`` re-sent it: ``power_grasp``, ``open_hand``, ``hold`` closed the hand again.
"""

from __future__ import annotations

import os

import pytest

from shared_control.errors import HardwareError
from shared_control.hardware import Rob0142, Rob0142Emulator

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs POSIX ptys")


def test_power_grasp_open_hand_hold_with_a_late_reply():
    """The exact sequence of the report, with a deterministic reply schedule.

    timeout 0.6 s, first resend 0.1 s after it.  The first ``S`` of ``power_grasp`` is
    answered 0.9 s late (after the resend went out), the resend's reply 0.4 s late, so the
    resend's reply arrives at 1.1 s, while the driver may already be waiting for ``open_hand``.
    """
    with Rob0142Emulator() as emu, Rob0142(
        emu.port, timeout_s=0.6, retries=2, backoff_s=0.1, max_backoff_s=0.1
    ) as hand:
        grasp = hand.angles_of("power_grasp")
        opened = hand.angles_of("open_hand")
        emu.delay_replies([0.9, 0.4])
        assert hand.actuate("power_grasp") == grasp
        assert hand.actuate("open_hand") == opened
        assert hand.targets == opened
        assert hand.actuate("hold") == opened
        assert emu.state()[1] == opened  # the hand stays open
        sets = [c.angles for c in emu.commands("S")]
        assert sets[-2:] == [opened, opened]  # open_hand, then hold re-sent it
        assert hand.stats.stale_replies >= 1


@pytest.mark.parametrize("delay_s", [0.3, 0.4])
def test_replies_always_later_than_the_timeout_confirm_nothing(delay_s):
    """Every reply 0.3-0.4 s late against a 0.2 s timeout: no call may succeed on another
    command's reply, and no ``S`` of the grasp is sent after the ``open_hand`` one."""
    with Rob0142Emulator() as emu, Rob0142(
        emu.port, timeout_s=0.2, retries=2, backoff_s=0.05, max_backoff_s=0.05
    ) as hand:
        grasp = hand.angles_of("power_grasp")
        opened = hand.angles_of("open_hand")
        emu.reply_delay_s = delay_s
        outcomes = {}
        for name in ("power_grasp", "open_hand", "hold"):
            try:
                outcomes[name] = hand.actuate(name)
            except HardwareError:
                outcomes[name] = None
        assert outcomes == {"power_grasp": None, "open_hand": None, "hold": None}
        sets = [c.angles for c in emu.commands("S")]
        if opened in sets:
            assert grasp not in sets[sets.index(opened):]
        assert hand.targets in (None, hand.safe_angles)
        emu.reply_delay_s = 0.0
        hand.safe_on_close = False


def test_a_slow_hand_works_with_a_timeout_above_its_latency():
    with Rob0142Emulator(reply_delay_s=0.3) as emu, Rob0142(emu.port, timeout_s=1.5) as hand:
        for name in ("power_grasp", "open_hand", "hold"):
            hand.actuate(name)
        assert hand.targets == hand.angles_of("open_hand")
        assert hand.stats.retries == 0 and hand.stats.stale_replies == 0


def test_reply_angles_outside_the_servo_range_are_a_protocol_error(scripted_hand):
    """A reply with angles the hand cannot have (200 degrees) is refused at once instead of
    becoming ``targets`` (which made the next ``hold`` fail with a bare ValueError)."""
    def answer(body):
        kind, seq = body.split(",")[:2]
        if kind == "P":
            return f"OK,P,{seq},ROB0142,2.0"
        if kind == "L":
            return f"OK,L,{seq},5,150,5,170,5,170,5,170,5,170"
        if kind == "S":
            return f"OK,S,{seq},200,160,160,160,160"
        return None

    device = scripted_hand(answer)
    hand = Rob0142(device.port, timeout_s=0.5, retries=0, connect=False, safe_on_close=False)
    with pytest.raises(HardwareError, match="200"):
        hand.actuate("power_grasp")
    assert hand.targets is None
    with pytest.raises(HardwareError, match="200"):
        hand.actuate("hold")
    hand.close()
