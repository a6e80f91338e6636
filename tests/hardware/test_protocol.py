"""The line protocol in Python: framing, checksums, commands, replies."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared_control.errors import HardwareError
from shared_control.hardware import (
    ERROR_CODES,
    MAX_LINE,
    Command,
    FrameError,
    checksum,
    decode_frame,
    encode_frame,
    encode_set,
    parse_command,
    parse_reply,
)
from shared_control.hardware._protocol import (
    PROTOCOL_VERSION,
    encode_command,
    encode_limits,
    encode_ping,
    encode_read,
)


def test_checksum_is_xor_of_body_bytes():
    assert checksum("P") == 0x50
    assert checksum("PR") == 0x50 ^ 0x52
    assert checksum(b"") == 0
    # NMEA's textbook sentence, to pin the algorithm to the well-known one.
    assert checksum("GPGLL,5300.97914,N,00259.98174,E,125926,A") == 0x28


def test_encode_known_frames():
    assert PROTOCOL_VERSION == 2
    assert encode_ping(1) == b"P,1*4D\n"
    assert encode_read(22) == b"R,22*7E\n"
    assert encode_limits(999) == b"L,999*59\n"
    body = "S,7,90,45,45,45,45"
    assert encode_set([90, 45, 45, 45, 45], 7) == f"{body}*{checksum(body):02X}\n".encode()
    assert encode_command("P", 0) == b"P,0*4C\n"


@pytest.mark.parametrize(
    ("kind", "seq", "angles"),
    [("X", 1, ()), ("P", -1, ()), ("P", 1000, ()), ("P", 1.0, ()), ("P", True, ()),
     ("R", 1, (1, 2, 3, 4, 5)), ("S", 1, ())],
)
def test_encode_command_validates(kind, seq, angles):
    with pytest.raises(ValueError):
        encode_command(kind, seq, angles)


@settings(deadline=None)
@given(st.lists(st.integers(0, 180), min_size=5, max_size=5), st.integers(0, 999))
def test_set_round_trip(angles, seq):
    frame = encode_set(angles, seq)
    assert len(frame) - 1 <= MAX_LINE
    assert parse_command(decode_frame(frame)) == Command("S", seq, tuple(angles))


@settings(deadline=None)
@given(st.text(st.characters(min_codepoint=0x20, max_codepoint=0x7E, exclude_characters="*"),
               min_size=1, max_size=MAX_LINE - 3))
def test_any_body_round_trips(body):
    assert decode_frame(encode_frame(body)) == body


@pytest.mark.parametrize(
    ("line", "code"),
    [
        (b"P*51\n", "CKSUM"),           # wrong checksum
        (b"S,90,45,45,45,45*00\n", "CKSUM"),
        (b"P\n", "FRAME"),              # no trailer
        (b"P*5\n", "FRAME"),            # one hex digit
        (b"P*5G\n", "FRAME"),           # not hex
        (b"*00\n", "FRAME"),            # empty body
        (b"P*R*50\n", "FRAME"),         # second star
        (b"P\x00*50\n", "CHAR"),        # control byte
        ("Pé*50\n".encode(), "CHAR"),   # non-ASCII (UTF-8 bytes)
        (b"\xff\xfe\n", "CHAR"),        # garbage
        (b"A" * (MAX_LINE + 1) + b"\n", "LONG"),
        (b"\x00" * (MAX_LINE + 5) + b"\n", "LONG"),  # LONG is checked before CHAR
    ],
)
def test_bad_frames_are_rejected_with_their_code(line, code):
    with pytest.raises(FrameError) as info:
        decode_frame(line)
    assert info.value.code == code
    assert isinstance(info.value, HardwareError)
    assert code in ERROR_CODES


def test_frame_tolerances():
    assert decode_frame(b"P*50\r\n") == "P"        # CRLF
    assert decode_frame(b"P*50") == "P"            # no newline
    assert decode_frame(b"L*4c\n") == "L"          # lower-case hex
    assert decode_frame(b"\n") == ""               # empty line: resync, not an error
    assert decode_frame(b"\r\r\n") == ""
    body = "A" * (MAX_LINE - 3)
    assert decode_frame(encode_frame(body)) == body  # exactly MAX_LINE characters
    with pytest.raises(TypeError):
        decode_frame("P*50")  # type: ignore[arg-type]


def test_encode_frame_refuses_what_cannot_be_sent():
    for body in ["", "a*b", "é", "tab\there", "A" * (MAX_LINE - 2)]:
        with pytest.raises(ValueError):
            encode_frame(body)


@pytest.mark.parametrize(
    "angles", [[90, 45, 45, 45], [1, 2, 3, 4, 5, 6], [-1, 0, 0, 0, 0], [181, 0, 0, 0, 0],
               [1.5, 0, 0, 0, 0], [True, 0, 0, 0, 0]],
)
def test_encode_set_validates(angles):
    with pytest.raises(ValueError):
        encode_set(angles, 1)


@pytest.mark.parametrize(
    ("body", "code", "seq"),
    [
        ("X", "CMD", None), ("PP", "CMD", None), ("s,1,2,3,4,5,6", "CMD", 1), (",", "CMD", None),
        (",5", "CMD", 5), ("X,12,3", "CMD", 12), ("X,1234", "CMD", None),
        ("P", "ARGS", None), ("R", "ARGS", None), ("L", "ARGS", None),  # protocol 1 frames
        ("P,1,1", "ARGS", 1), ("R,", "ARGS", None), ("L,x", "ARGS", None), ("P,1,", "ARGS", 1),
        ("P,1000", "ARGS", None), ("P,-1", "ARGS", None), ("P, 1", "ARGS", None),
        ("S", "ARGS", None), ("S,", "ARGS", None), ("S,3", "ARGS", 3), ("S,3,", "ARGS", 3),
        ("S,3,1,2,3,4", "ARGS", 3), ("S,3,1,2,3,4,5,6", "ARGS", 3), ("S,1,2,3,4,5", "ARGS", 1),
        ("S,3,1,2,3,4,", "ARGS", 3), ("S,3,1,2,3,4,-5", "ARGS", 3),
        ("S,3,1,2,3,4,1000", "ARGS", 3), ("S,3,1,2,3,4, 5", "ARGS", 3),
        ("S,3,1,2,3,4,5.0", "ARGS", 3), ("S,3,1,2,3,4,999", "RANGE", 3),
        ("S,0,181,0,0,0,0", "RANGE", 0), ("S,0001,1,2,3,4,5", "ARGS", None),
    ],
)
def test_bad_commands(body, code, seq):
    with pytest.raises(FrameError) as info:
        parse_command(body)
    assert (info.value.code, info.value.seq) == (code, seq)


def test_good_commands():
    assert parse_command("P,0") == Command("P", 0)
    assert parse_command("R,999") == Command("R", 999)
    assert parse_command("L,007") == Command("L", 7)
    assert parse_command("S,12,0,180,007,45,5") == Command("S", 12, (0, 180, 7, 45, 5))


def test_replies():
    r = parse_reply("OK,R,41,15,20,20,20,20,1")
    assert r.ok and r.kind == "R" and r.seq == 41 and r.error is None
    assert r.ints(6) == (15, 20, 20, 20, 20, 1)
    with pytest.raises(FrameError):
        r.ints(5)
    e = parse_reply("ERR,CKSUM")
    assert not e.ok and e.error == "CKSUM" and e.seq is None
    e = parse_reply("ERR,RANGE,17")
    assert not e.ok and e.error == "RANGE" and e.seq == 17
    for body in ["OK", "OK,X", "OK,P", "OK,P,x", "OK,P,1000", "ERR", "ERR,", "ERR,A,B",
                 "ERR,A,1,2", "ERR,,1", "HELLO", "P"]:
        with pytest.raises(FrameError):
            parse_reply(body)
    with pytest.raises(FrameError):
        parse_reply("OK,S,1,1,2,x,4,5").ints(5)
