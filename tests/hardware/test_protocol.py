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
from shared_control.hardware._protocol import encode_limits, encode_ping, encode_read


def test_checksum_is_xor_of_body_bytes():
    assert checksum("P") == 0x50
    assert checksum("PR") == 0x50 ^ 0x52
    assert checksum(b"") == 0
    # NMEA's textbook sentence, to pin the algorithm to the well-known one.
    assert checksum("GPGLL,5300.97914,N,00259.98174,E,125926,A") == 0x28


def test_encode_known_frames():
    assert encode_ping() == b"P*50\n"
    assert encode_read() == b"R*52\n"
    assert encode_limits() == b"L*4C\n"
    body = "S,90,45,45,45,45"
    assert encode_set([90, 45, 45, 45, 45]) == f"{body}*{checksum(body):02X}\n".encode()


@settings(deadline=None)
@given(st.lists(st.integers(0, 180), min_size=5, max_size=5))
def test_set_round_trip(angles):
    frame = encode_set(angles)
    assert len(frame) - 1 <= MAX_LINE
    assert parse_command(decode_frame(frame)) == Command("S", tuple(angles))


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
        encode_set(angles)


@pytest.mark.parametrize(
    ("body", "code"),
    [
        ("X", "CMD"), ("PP", "CMD"), ("s,1,2,3,4,5", "CMD"), (",", "CMD"),
        ("P,1", "ARGS"), ("R,", "ARGS"), ("L,x", "ARGS"),
        ("S", "ARGS"), ("S,", "ARGS"), ("S,1,2,3,4", "ARGS"), ("S,1,2,3,4,5,6", "ARGS"),
        ("S,1,2,3,4,", "ARGS"), ("S,1,2,3,4,-5", "ARGS"), ("S,1,2,3,4,1000", "ARGS"),
        ("S,1,2,3,4, 5", "ARGS"), ("S,1,2,3,4,5.0", "ARGS"), ("S,1,2,3,4,999", "RANGE"),
        ("S,181,0,0,0,0", "RANGE"),
    ],
)
def test_bad_commands(body, code):
    with pytest.raises(FrameError) as info:
        parse_command(body)
    assert info.value.code == code


def test_good_commands():
    assert parse_command("P") == Command("P")
    assert parse_command("R") == Command("R")
    assert parse_command("L") == Command("L")
    assert parse_command("S,0,180,007,45,5") == Command("S", (0, 180, 7, 45, 5))


def test_replies():
    r = parse_reply("OK,R,15,20,20,20,20,1")
    assert r.ok and r.kind == "R" and r.error is None
    assert r.ints(6) == (15, 20, 20, 20, 20, 1)
    with pytest.raises(FrameError):
        r.ints(5)
    e = parse_reply("ERR,CKSUM")
    assert not e.ok and e.error == "CKSUM"
    for body in ["OK", "OK,X", "ERR", "ERR,", "ERR,A,B", "HELLO", "P"]:
        with pytest.raises(FrameError):
            parse_reply(body)
    with pytest.raises(FrameError):
        parse_reply("OK,S,1,2,x,4,5").ints(5)
