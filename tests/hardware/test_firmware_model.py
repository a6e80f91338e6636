"""The firmware logic (FirmwareModel) without I/O: clamping, slew, watchdog, framing."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from shared_control.hardware import (
    DEFAULT_LIMITS,
    MAX_LINE,
    RELAX_ANGLES,
    FirmwareModel,
    decode_frame,
    encode_frame,
    encode_set,
    parse_reply,
)
from shared_control.hardware._protocol import encode_read


def ask(model: FirmwareModel, frame: bytes, now_ms: int):
    replies = model.feed(frame, now_ms)
    assert len(replies) == 1
    return parse_reply(decode_frame(replies[0]))


def test_boot_state_is_relaxed():
    m = FirmwareModel()
    r = ask(m, encode_read(1), 0)
    assert r.ints(6) == (*RELAX_ANGLES, 1)  # flags: relaxed, not moving


def test_set_clamps_to_finger_limits():
    m = FirmwareModel()
    r = ask(m, encode_set([180, 0, 100, 180, 3], 1), 0)
    assert r.ints(5) == (150, 5, 100, 170, 5)
    assert m.targets == [150, 5, 100, 170, 5]
    m2 = FirmwareModel(limits=[(0, 90)] * 5, relax=[100, 0, 0, 0, 0])
    assert m2.relax == (90, 0, 0, 0, 0)  # the relax posture is clamped as well


def test_slew_is_60_degrees_per_100_ms():
    m = FirmwareModel()
    ask(m, encode_set([15, 140, 20, 20, 20], 1), 1000)  # index 20 -> 140
    r = ask(m, encode_read(1), 1100)
    assert r.ints(6) == (15, 80, 20, 20, 20, 2)  # 10 ticks x 6 deg, moving
    m.update(1200)
    assert m.positions[1] == 140 and not m.moving


def test_watchdog_relaxes_after_500_ms_without_valid_command():
    m = FirmwareModel()
    ask(m, encode_set([100, 100, 100, 100, 100], 1), 0)
    m.update(490)
    assert not m.relaxed and m.targets == [100] * 5
    m.update(500)
    assert m.relaxed and m.targets == list(RELAX_ANGLES)
    m.update(2000)
    assert m.positions == list(RELAX_ANGLES)


def test_valid_commands_feed_the_watchdog_and_bad_frames_do_not():
    m = FirmwareModel()
    ask(m, encode_set([100] * 5, 1), 0)
    for t in range(300, 3000, 300):
        assert ask(m, encode_read(1), t).ok  # R feeds the watchdog too
    assert not m.relaxed
    for t in range(3100, 3700, 100):
        assert ask(m, b"R,1*00\n", t).error == "CKSUM"
    assert m.relaxed
    # Only a new S leaves the relaxed state.
    assert ask(m, encode_read(1), 3700).ints(6)[-1] & 1
    ask(m, encode_set([100] * 5, 1), 3710)
    assert not m.relaxed


def test_idle_fast_path_matches_tick_by_tick_stepping():
    fast, slow = FirmwareModel(), FirmwareModel()
    for model in (fast, slow):
        ask(model, encode_set([150, 170, 170, 170, 170], 1), 7)
    fast.update(100_000)
    for t in range(7, 100_001):
        slow.update(t)
        if t in (300, 509, 510, 520):
            assert slow.relaxed == (t >= 510), t  # first 10 ms tick >= 500 ms after 7
    assert (fast.positions, fast.targets, fast.relaxed) == (
        slow.positions, slow.targets, slow.relaxed)


def test_millis_wrap_around():
    start = 2**32 - 200
    m = FirmwareModel(now_ms=start)
    ask(m, encode_set([100] * 5, 1), start)
    m.update((start + 400) % 2**32)  # past the wrap
    assert not m.relaxed
    m.update((start + 510) % 2**32)
    assert m.relaxed


def test_every_reply_echoes_the_sequence_number():
    m = FirmwareModel()
    assert m.feed(encode_frame("P,17"), 0) == [encode_frame("OK,P,17,ROB0142,2.0")]
    assert m.feed(encode_set([0, 90, 180, 5, 6], 999), 0) == [
        encode_frame("OK,S,999,5,90,170,5,6")]
    assert m.feed(encode_frame("R,007"), 0) == [encode_frame("OK,R,7,15,20,20,20,20,2")]
    assert m.feed(encode_frame("L,0"), 0) == [
        encode_frame("OK,L,0,5,150,5,170,5,170,5,170,5,170")]
    # Errors about intact frames carry it too; damaged frames cannot.
    assert m.feed(encode_frame("S,5,181,0,0,0,0"), 0) == [encode_frame("ERR,RANGE,5")]
    assert m.feed(encode_frame("X,6"), 0) == [encode_frame("ERR,CMD,6")]
    assert m.feed(encode_frame("P"), 0) == [encode_frame("ERR,ARGS")]  # a protocol 1 ping
    assert m.feed(b"P,8*00\n", 0) == [encode_frame("ERR,CKSUM")]
    assert [c.seq for c in m.executed] == [17, 999, 7, 0]


def test_line_reader_framing():
    m = FirmwareModel()
    frame = encode_set([90] * 5, 1)
    # A frame split across reads, a CRLF, an empty line and two frames in one read.
    assert m.feed(frame[:5], 0) == []
    assert len(m.feed(frame[5:-1] + b"\r\n", 0)) == 1
    assert m.feed(b"\n\n", 0) == []
    assert len(m.feed(encode_read(1) + encode_read(1), 0)) == 2
    # Overflow: one ERR,LONG at the newline, and the reader recovers for the next frame.
    assert m.feed(b"S" * (3 * MAX_LINE), 0) == []
    assert m.feed(b"\n", 0) == [encode_frame("ERR,LONG")]
    assert m.feed(b"\xc3\xa9*00\n", 0) == [encode_frame("ERR,CHAR")]
    assert ask(m, encode_read(1), 0).ok
    assert m.rejected == ["LONG", "CHAR"]
    assert [c.kind for c in m.executed] == ["S", "R", "R", "R"]


@pytest.mark.parametrize("kwargs", [
    {"limits": [(0, 180)] * 4}, {"limits": [(100, 50)] * 5}, {"step_deg": 0},
    {"watchdog_ms": 0}, {"relax": [0] * 6},
])
def test_bad_configuration(kwargs):
    with pytest.raises(ValueError):
        FirmwareModel(**kwargs)


def test_default_limits_are_what_the_model_reports():
    m = FirmwareModel()
    r = ask(m, encode_frame("L,1"), 0)
    v = r.ints(10)
    assert tuple(zip(v[::2], v[1::2], strict=True)) == DEFAULT_LIMITS


def test_the_session_in_the_docs_is_what_the_firmware_answers():
    doc = Path(__file__).resolve().parents[2] / "docs" / "hardware.md"
    if not doc.exists():
        pytest.skip("docs/hardware.md not present")
    rows = re.findall(r"^ *(\d+) +(\S+\*[0-9A-F]{2}) +(\S+\*[0-9A-F]{2})", doc.read_text(),
                      flags=re.MULTILINE)
    assert len(rows) >= 5
    m = FirmwareModel()
    for t, host, hand in rows:
        assert m.feed(host.encode() + b"\n", int(t)) == [hand.encode() + b"\n"], host
