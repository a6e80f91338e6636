"""The Rob0142 driver against the emulator over a pseudo-terminal."""

from __future__ import annotations

import itertools
import math
import os
import threading
import time
from collections.abc import Callable
from types import SimpleNamespace

import pytest

from shared_control.data import DEFAULT_POSTURES as TRUTH
from shared_control.data import HandPosture, default_profile
from shared_control.errors import HardwareError, ProfileError, UnknownLabelError
from shared_control.hardware import (
    DEFAULT_LIMITS,
    RELAX_ANGLES,
    ManualClock,
    Rob0142,
    Rob0142Emulator,
    flexion_to_angles,
)

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs POSIX ptys")


def eventually(fn: Callable[[], object], timeout_s: float = 10.0, pause_s: float = 0.05):
    """Call ``fn`` until it returns without raising (returning its result) or time runs out."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return fn()
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(pause_s)



def deg(name):
    """The angles of a posture of the truth on a hand with the default limits."""
    return flexion_to_angles(TRUTH[name].flexion)


SAFE = deg("relax")  # the safe posture of a driver without a profile


def clamp(angles):
    return tuple(min(max(a, lo), hi) for a, (lo, hi) in zip(angles, DEFAULT_LIMITS, strict=True))


def S(*angles):
    return ("S", tuple(angles))


P, L = ("P", ()), ("L", ())


def sent(emulator):
    """What the emulator executed, without the sequence numbers: [(kind, angles), ...]."""
    return [(c.kind, c.angles) for c in emulator.commands()]


def assert_resumed_safely(commands, posture):
    """Ping first, then the safe posture, then the requested one, and no other S in between.

    (Pings may repeat when an attempt timed out on a loaded machine.)"""
    sets = [(c.kind, c.angles) for c in commands if c.kind == "S"]
    assert sets == [S(*SAFE), S(*posture)]
    assert commands[0].kind == "P"


def test_connect_pings_then_commands_the_safe_posture(hand, emulator):
    assert hand.link_up
    assert hand.firmware_version == "2.0"
    assert sent(emulator) == [P, L, S(*SAFE)]
    assert hand.targets == SAFE == hand.safe_angles
    assert hand.hand_limits == DEFAULT_LIMITS
    seqs = [c.seq for c in emulator.commands()]
    assert [(b - a) % 1000 for a, b in itertools.pairwise(seqs)] == [1, 1]
    assert hand.ping() == "2.0"
    assert hand.limits() == DEFAULT_LIMITS


def test_every_actuation_of_the_table(hand, emulator):
    hand.actuate("power_grasp")
    for name, entry in TRUTH.items():
        before = hand.targets
        expected = hand.angles_of(name)  # a preview sends nothing
        got = hand.actuate(name)
        assert got == expected, name
        if entry == "hold" or (isinstance(entry, HandPosture) and not entry.moves_fingers):
            assert got == before, name  # no wrist on the ROB0142: the fingers hold
        elif entry == "tighten_grip":
            assert all(g >= b for g, b in zip(got, before, strict=True)) and got != before
        elif entry == "release":
            assert got == deg("open_hand")
        else:
            assert got == deg(name), name
        assert emulator.state()[1] == got, name
        assert hand.last_actuation == name


def test_tighten_repeatedly_stops_at_the_limits(hand):
    hand.actuate("finger_point")
    for _ in range(10):
        got = hand.actuate("tighten_grip")
    assert got == (150, 5, 170, 170, 170)  # the pointing index stays straight
    assert hand.actuate("release") == (5, 5, 5, 5, 5)
    assert hand.actuate("tighten_grip") == (5, 5, 5, 5, 5)  # nothing engaged after a release


def test_set_angles_becomes_the_grip_that_tighten_and_hold_act_on(hand):
    assert hand.set_angles([100, 5, 90, 20, 20]) == (100, 5, 90, 20, 20)
    assert hand.actuate("hold") == (100, 5, 90, 20, 20)
    assert hand.actuate("wrist_supinate") == (100, 5, 90, 20, 20)
    # Thumb and middle are engaged (flexion >= 0.3), 20 degrees per step on a ROB0142 finger.
    assert hand.actuate("tighten_grip") == (118, 5, 111, 20, 20)


def test_unknown_actuation_sends_nothing(hand, emulator):
    n = len(emulator.commands())
    with pytest.raises(UnknownLabelError, match="'fly'"):
        hand.actuate("fly")
    assert len(emulator.commands()) == n


def test_set_and_read_angles_follow_the_slew(hand, clock):
    assert hand.set_angles([15, 170.4, 20, 20, 20.0]) == (15, 170, 20, 20, 20)
    clock.advance(0.1)
    status = hand.status()
    assert status.moving and not status.relaxed
    assert status.angles == (15, 80, 20, 20, 20)  # 60 degrees in 0.1 s
    clock.advance(0.2)
    assert hand.read_angles() == (15, 170, 20, 20, 20)
    assert not hand.status().moving


@pytest.mark.parametrize(
    "angles", [[1, 2, 3, 4], [0] * 6, [181, 0, 0, 0, 0], [-1, 0, 0, 0, 0],
               [math.nan, 0, 0, 0, 0], ["a", 0, 0, 0, 0], 5],
)
def test_set_angles_validates_before_sending(hand, emulator, angles):
    n = len(emulator.commands())
    with pytest.raises(ValueError):
        hand.set_angles(angles)
    assert len(emulator.commands()) == n


def test_watchdog_relaxes_the_hand_and_keepalive_restores(hand, clock, emulator):
    hand.actuate("power_grasp")
    clock.advance(0.6)  # no command for 600 ms
    status = hand.status()
    assert status.relaxed
    clock.advance(0.3)
    assert hand.read_angles() == RELAX_ANGLES
    hand.keepalive()  # re-sends the power grasp
    assert emulator.state()[1] == deg("power_grasp")
    assert not hand.status().relaxed


def test_keepalive_feeds_the_watchdog(hand, clock, emulator):
    hand.actuate("key_grip")
    for _ in range(10):
        clock.advance(0.4)
        hand.keepalive()
    clock.advance(0.4)
    positions, targets, relaxed = emulator.state()
    assert not relaxed
    assert targets == positions == deg("key_grip")
    assert sent(emulator)[-1] == S(*deg("key_grip"))


def test_watchdog_in_real_time():
    with Rob0142Emulator() as emu, Rob0142(emu.port, timeout_s=2.0) as hand:
        hand.actuate("power_grasp")
        time.sleep(0.8)  # longer than the 0.5 s watchdog, whatever the load
        assert hand.status().relaxed
        assert emu.state()[1] == RELAX_ANGLES


def test_profile_vocabulary_and_safe_posture(emulator):
    profile = SimpleNamespace(actuations=("open_hand", "power_grasp", "my_grip", "squeeze"),
                              safe_actuation="open_hand")
    overrides = {"my_grip": [0.2, 0.3, 0.4, 0.5, 0.6], "squeeze": "tighten_grip"}
    with Rob0142(emulator.port, timeout_s=2.0, profile=profile, postures=overrides) as hand:
        assert hand.actuations == profile.actuations
        assert sent(emulator)[-1] == S(5, 5, 5, 5, 5)
        assert hand.actuate("my_grip") == (34, 55, 71, 88, 104)
        assert hand.actuate("squeeze") == (34, 75, 92, 108, 125)  # the thumb is not engaged
        with pytest.raises(UnknownLabelError):
            hand.actuate("l_grip")  # in the default table but not in this profile
    assert sent(emulator)[-1] == S(5, 5, 5, 5, 5)  # closing commands the safe posture


def test_bad_overrides_are_reported_before_any_io():
    with pytest.raises(ProfileError, match=r"postures\.my_grip\.thumb"):
        Rob0142("/nonexistent", postures={"my_grip": {"thumb": 40}})
    with pytest.raises(ProfileError, match="relative"):
        Rob0142("/nonexistent", postures={"hold": [0, 0, 0, 0, 0]})


def test_postures_follow_the_limits_the_hand_reports():
    """Recalibrated CONFIG in the sketch: the host maps flexion to the hand's own ranges."""
    limits = [(10, 100), (20, 120), (0, 180), (30, 90), (5, 170)]
    with Rob0142Emulator(clock=ManualClock(), limits=limits) as emu, \
            Rob0142(emu.port, timeout_s=2.0) as hand:
        assert hand.hand_limits == tuple(limits)
        assert hand.actuate("open_hand") == (10, 20, 0, 30, 5)
        assert hand.actuate("power_grasp") == flexion_to_angles(TRUTH["power_grasp"].flexion,
                                                                limits)
        assert hand.stats.bad_replies == 0  # no reply needed clamping: all within the ranges


def test_profile_problems_are_reported_before_any_io():
    with pytest.raises(UnknownLabelError, match="my_grip"):
        Rob0142("/nonexistent", profile=SimpleNamespace(actuations=("relax", "my_grip"),
                                                        safe_actuation="relax"))
    with pytest.raises(ProfileError, match="not one of"):
        Rob0142("/nonexistent", profile=SimpleNamespace(actuations=("relax",),
                                                        safe_actuation="open_hand"))


def test_paper_profile_is_covered_by_the_table():
    profile = default_profile()
    hand = Rob0142("loop://", profile=profile, connect=False)
    assert hand.actuations == profile.actuations
    assert hand.safe_actuation == profile.safe_actuation == "hold"
    assert hand.safe_angles == RELAX_ANGLES  # a relative actuation cannot be resumed from


def test_hold_as_safe_actuation_resumes_from_relax(emulator):
    profile = SimpleNamespace(actuations=("power_grasp", "hold"), safe_actuation="hold")
    with Rob0142(emulator.port, timeout_s=2.0, profile=profile) as hand:
        assert hand.safe_angles == RELAX_ANGLES
        assert sent(emulator) == [P, L, S(*RELAX_ANGLES)]
        hand.actuate("power_grasp")
        assert hand.actuate("hold") == deg("power_grasp")


def test_damaged_replies_are_retried(emulator):
    with Rob0142(emulator.port, timeout_s=2.0, retries=3, backoff_s=0.01) as hand:
        emulator.corrupt_replies(2)
        assert hand.actuate("tripod_grip") == deg("tripod_grip")
        assert hand.stats.bad_replies == 2 and hand.stats.retries == 2
        assert hand.link_up


def test_damaged_requests_are_retried(hand, emulator):
    emulator.corrupt_requests(1)
    assert hand.ping() == "2.0"
    assert emulator.errors() == ["CKSUM"]
    assert hand.stats.retries == 1


def test_lost_reply_times_out_and_is_retried(emulator):
    with Rob0142(emulator.port, timeout_s=0.5, retries=3, backoff_s=0.01) as hand:
        emulator.drop_replies(1)
        assert hand.actuate("hook_grip") == deg("hook_grip")
        assert hand.stats.timeouts >= 1
        assert hand.link_up


def test_rejected_command_is_not_retried_nor_a_link_fault(scripted_hand):
    """ERR,ARGS/RANGE/CMD with our sequence number: the hand understood the frame and refused
    it, which is a driver/firmware mismatch: raised at once, no resend, the link stays up."""
    def answer(body):
        kind, seq = body.split(",")[:2]
        return {"P": f"OK,P,{seq},ROB0142,2.0", "L": f"OK,L,{seq},5,150,5,170,5,170,5,170,5,170",
                "S": f"ERR,RANGE,{seq}"}.get(kind)

    device = scripted_hand(answer)
    hand = Rob0142(device.port, timeout_s=1.0, connect=False, safe_on_close=False)
    with pytest.raises(HardwareError, match="ERR,RANGE"):
        hand.actuate("power_grasp")  # the first S, the one of the bring-up, is refused
    with pytest.raises(HardwareError, match="ERR,RANGE"):
        hand.connect()
    assert [b[0] for b in device.received] == ["P", "L", "S", "P", "L", "S"]
    assert hand.stats.retries == 0
    hand.close()


@pytest.mark.parametrize(
    ("ping", "match"),
    [("ERR,ARGS", "does not speak protocol 2"), ("OK,P,{seq},ROB0142,3.1", "protocol 3")],
)
def test_firmware_of_another_protocol_version_is_refused(scripted_hand, ping, match):
    """Firmware 1.x answers ``P,<seq>`` with ERR,ARGS (no sequence number); 3.x says so."""
    def answer(body):
        return ping.format(seq=body.split(",")[1])

    device = scripted_hand(answer)
    with pytest.raises(HardwareError, match=match):
        Rob0142(device.port, timeout_s=1.0, retries=2)
    assert len(device.received) == 1  # not retried


def test_silent_hand_marks_the_link_down_then_recovers_safely(emulator):
    hand = Rob0142(emulator.port, timeout_s=0.2, retries=1, backoff_s=0.01, max_backoff_s=0.05)
    with hand:
        hand.actuate("power_grasp")
        emulator.mute = True
        with pytest.raises(HardwareError, match="no valid reply"):
            hand.actuate("closed_pinch")
        assert not hand.link_up and hand.stats.link_losses == 1
        with pytest.raises(HardwareError):
            hand.keepalive()  # still silent: a reconnection attempt fails
        n = len(emulator.commands())
        emulator.mute = False
        assert eventually(lambda: hand.actuate("closed_pinch")) == deg("closed_pinch")
        assert hand.link_up and hand.stats.reconnects == 1
        # Back on the link: ping, the safe posture, then what was asked.
        assert_resumed_safely(emulator.commands()[n:], deg("closed_pinch"))


def test_unplugged_hand_reconnects_on_the_same_path(tmp_path):
    link = tmp_path / "rob0142"
    first = Rob0142Emulator(link=link)
    first.start()
    hand = Rob0142(str(link), timeout_s=1.0, retries=1, backoff_s=0.01, max_backoff_s=0.1)
    try:
        hand.actuate("spherical_grip")
        first.stop()  # unplugged
        with pytest.raises(HardwareError):
            hand.actuate("spherical_grip")
        assert not hand.link_up
        with pytest.raises(HardwareError):
            eventually(lambda: hand.keepalive(), timeout_s=0.3)  # nothing to connect to
        with Rob0142Emulator(link=link) as second:  # plugged back in
            eventually(lambda: hand.actuate("spherical_grip"))
            assert hand.link_up
            assert_resumed_safely(second.commands(), deg("spherical_grip"))
    finally:
        hand.close()
        first.stop()


def test_reconnect_to_a_new_port():
    first, second = Rob0142Emulator(), Rob0142Emulator()
    first.start()
    second.start()  # before first stops, so the kernel cannot hand out the same pty
    try:
        old_port = first.port
        hand = Rob0142(old_port, timeout_s=1.0, retries=0)
        first.stop()
        with pytest.raises(HardwareError):
            hand.read_angles()
        with pytest.raises(RuntimeError):
            _ = first.port  # a stopped emulator has no port
        with second, hand:
            assert second.port != old_port
            hand.reconnect(second.port)
            assert hand.link_up and hand.targets == SAFE
            assert sent(second)[:3] == [P, L, S(*SAFE)]
    finally:
        first.stop()


def test_backoff_spaces_reconnection_attempts(tmp_path):
    with pytest.raises(HardwareError, match="cannot open"):
        Rob0142(str(tmp_path / "absent"))
    hand = Rob0142(str(tmp_path / "absent"), connect=False, backoff_s=5.0, max_backoff_s=5.0)
    with pytest.raises(HardwareError, match="cannot open"):
        hand.ping()  # tries, fails
    with pytest.raises(HardwareError, match="next reconnection attempt"):
        hand.ping()  # within the backoff: fails fast without touching the port
    assert hand.stats.io_errors == 1


def test_loop_url_opens_but_an_echo_is_not_a_hand():
    with pytest.raises(HardwareError, match="not a reply"):
        Rob0142("loop://", timeout_s=0.1, retries=0)
    hand = Rob0142("loop://", timeout_s=0.1, retries=1, backoff_s=0.0, connect=False)
    with pytest.raises(HardwareError):
        hand.actuate("relax")
    # The first call is a reconnection, which makes a single attempt.
    assert not hand.link_up and hand.stats.bad_replies == hand.stats.exchanges == 1


def test_connect_false_connects_on_first_use(emulator):
    hand = Rob0142(emulator.port, timeout_s=2.0, connect=False)
    assert not hand.link_up and sent(emulator) == []
    assert hand.actuate("l_grip") == deg("l_grip")
    assert sent(emulator) == [P, L, S(*SAFE), S(*deg("l_grip"))]
    hand.close()


def test_closed_driver_refuses_calls(emulator):
    hand = Rob0142(emulator.port, timeout_s=2.0, safe_on_close=False)
    hand.actuate("power_grasp")
    hand.close()
    hand.close()  # idempotent
    assert sent(emulator)[-1] == S(*deg("power_grasp"))
    with pytest.raises(HardwareError, match="closed"):
        hand.keepalive()
    hand.connect()
    assert hand.ping() == "2.0"
    hand.close()


def test_two_threads_share_the_driver(hand):
    errors = []

    def work(name):
        try:
            for _ in range(40):
                hand.actuate(name)
                hand.keepalive()
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(n,)) for n in ("power_grasp", "open_hand")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert hand.stats.bad_replies == 0 and hand.stats.retries == 0


def test_emulator_lifecycle_errors():
    with pytest.raises(ValueError, match="limits"):
        Rob0142Emulator(limits=[(0, 180)] * 3)
    emu = Rob0142Emulator(clock=ManualClock())
    with pytest.raises(RuntimeError):
        _ = emu.port
    emu.start()
    try:
        with pytest.raises(RuntimeError):
            emu.start()
    finally:
        emu.stop()
