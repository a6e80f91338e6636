"""The ROB0142 serial line protocol (version 2): framing, checksums, commands and replies.

Pure functions, no I/O.  One frame is one line of printable ASCII::

    <body>*HH\n

where ``HH`` is the XOR of every byte of ``<body>`` as two hex digits (as in NMEA 0183). The
host sends commands (``P,<seq>``, ``R,<seq>``, ``L,<seq>``, ``S,<seq>,a0,a1,a2,a3,a4``); the
hand answers each valid command with ``OK,<command>,<seq>,...`` and each bad line with
``ERR,<code>`` (``ERR,<code>,<seq>`` when the frame arrived intact and its sequence number could
be read).  The sequence number (0-999) ties every reply to the command it answers, so a reply
that arrives late, after the host has given up on it and sent something else, is recognised and
discarded.  The full grammar, the error codes and the watchdog are in ``docs/hardware.md``;
``firmware/rob0142/protocol.h`` implements the same rules on the Arduino and a test checks both
against each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from shared_control._numbers import check_number
from shared_control.errors import HardwareError

__all__ = [
    "ANGLE_MAX",
    "DEVICE_ID",
    "ERROR_CODES",
    "FIRMWARE_VERSION",
    "FLAG_MOVING",
    "FLAG_RELAXED",
    "MAX_LINE",
    "N_FINGERS",
    "PROTOCOL_VERSION",
    "SEQ_MODULO",
    "TRANSIENT_ERRORS",
    "Command",
    "FrameError",
    "Reply",
    "checksum",
    "decode_frame",
    "encode_command",
    "encode_frame",
    "encode_limits",
    "encode_ping",
    "encode_read",
    "encode_set",
    "parse_command",
    "parse_reply",
]

N_FINGERS = 5
MAX_LINE = 64
"""Most characters in one frame, CR and LF excluded (body, ``*`` and the two hex digits)."""
ANGLE_MAX = 180
DEVICE_ID = "ROB0142"
PROTOCOL_VERSION = 2
"""Protocol version: the major number of :data:`FIRMWARE_VERSION`, checked by the driver."""
FIRMWARE_VERSION = "2.0"
SEQ_MODULO = 1000
"""Sequence numbers are 0 to ``SEQ_MODULO - 1`` (1-3 decimal digits); the host counts modulo
this."""
FLAG_RELAXED = 1
"""``R`` reply flag: the hand holds the relax posture (no ``S`` since boot or the watchdog)."""
FLAG_MOVING = 2
"""``R`` reply flag: at least one finger has not reached its target yet."""

ERROR_CODES: dict[str, str] = {
    "FRAME": "no '*HH' trailer, bad hex digits, empty body or a second '*'",
    "CKSUM": "the checksum does not match the body",
    "LONG": f"more than {MAX_LINE} characters before the newline",
    "CHAR": "a byte outside printable ASCII (0x20-0x7E) other than CR",
    "CMD": "unknown command",
    "ARGS": "no sequence number, wrong number of fields, or a field that is not 1-3 digits",
    "RANGE": f"an angle above {ANGLE_MAX}",
}
"""Error codes of ``ERR,<code>`` replies, in the order the hand checks them."""

TRANSIENT_ERRORS = frozenset({"FRAME", "CKSUM", "LONG", "CHAR"})
"""Codes that mean the line was damaged in transit; resending the same command may succeed."""

_COMMANDS = frozenset({"P", "R", "L", "S"})
_DIGITS = frozenset("0123456789")


class FrameError(HardwareError, ValueError):
    """A line that is not a valid frame.

    Parameters
    ----------
    code : str
        One of :data:`ERROR_CODES` (``FRAME``, ``CKSUM``, ``LONG``, ``CHAR`` for framing problems,
        ``CMD``, ``ARGS``, ``RANGE`` for bad command contents).
    message : str
        What is wrong, for people.
    seq : int, optional
        The sequence number of the offending frame, when it arrived intact and its sequence
        field could be read (the hand then echoes it: ``ERR,<code>,<seq>``).
    """

    def __init__(self, code: str, message: str, seq: int | None = None) -> None:
        self.code = code
        self.seq = seq
        super().__init__(f"{code}: {message}")


@dataclass(frozen=True)
class Command:
    """A parsed host command.

    Attributes
    ----------
    kind : str
        ``"P"`` (ping), ``"R"`` (read angles), ``"L"`` (read limits) or ``"S"`` (set angles).
    seq : int
        The sequence number, 0-999, which the reply echoes.
    angles : tuple of int
        The five requested flexion angles in degrees for ``S``, empty otherwise.
    """

    kind: str
    seq: int
    angles: tuple[int, ...] = ()


@dataclass(frozen=True)
class Reply:
    """A parsed reply of the hand.

    Attributes
    ----------
    ok : bool
        ``True`` for ``OK,...``, ``False`` for ``ERR,<code>``.
    kind : str
        The command answered (``P``, ``R``, ``L``, ``S``); empty for errors.
    seq : int or None
        The sequence number of the command answered; ``None`` for an ``ERR`` about a frame
        whose sequence number the hand could not read (a frame damaged in transit).
    fields : tuple of str
        The fields after the sequence number (``OK``) or the error code alone (``ERR``).
    """

    ok: bool
    kind: str
    seq: int | None
    fields: tuple[str, ...]

    @property
    def error(self) -> str | None:
        """The error code of an ``ERR`` reply, ``None`` for ``OK``."""
        return None if self.ok else self.fields[0]

    def ints(self, n: int) -> tuple[int, ...]:
        """The fields as exactly ``n`` non-negative integers.

        Raises
        ------
        FrameError
            With code ``ARGS`` when the count or a field is wrong.
        """
        if len(self.fields) != n or not all(_is_uint(f, 5) for f in self.fields):
            raise FrameError(
                "ARGS", f"reply to {self.kind} should hold {n} integers, got {self.fields!r}"
            )
        return tuple(int(f) for f in self.fields)


def checksum(body: bytes | str) -> int:
    """XOR of the bytes of ``body`` (ASCII when given as ``str``), 0-255."""
    data = body.encode("ascii") if isinstance(body, str) else body
    c = 0
    for b in data:
        c ^= b
    return c


def encode_frame(body: str) -> bytes:
    """Frame ``body`` as ``body*HH\\n``.

    Parameters
    ----------
    body : str
        Printable ASCII without ``*``, at most ``MAX_LINE - 3`` characters.

    Raises
    ------
    ValueError
        When the body could not be sent as one valid frame.
    """
    if not body:
        raise ValueError("frame body is empty")
    if len(body) > MAX_LINE - 3:
        raise ValueError(f"frame body is {len(body)} characters, at most {MAX_LINE - 3} fit")
    if not all(" " <= ch <= "~" for ch in body) or "*" in body:
        raise ValueError(f"frame body {body!r} must be printable ASCII without '*'")
    return f"{body}*{checksum(body):02X}\n".encode("ascii")


def decode_frame(line: bytes) -> str:
    """Check one received line and return its body.

    ``line`` may end with ``\\n``; CR bytes are ignored wherever they are (so CRLF works), as on
    the hand.  Checks run in the hand's order: ``LONG``, ``CHAR``, ``FRAME``, ``CKSUM``.

    Parameters
    ----------
    line : bytes
        One line as read from the port.

    Returns
    -------
    str
        The body (without ``*HH``); empty for an empty line, which is not an error.

    Raises
    ------
    FrameError
        With the code of the first problem found.
    """
    if not isinstance(line, bytes | bytearray):
        raise TypeError(f"line must be bytes, got {type(line).__name__}")
    data = bytes(line)
    if data.endswith(b"\n"):
        data = data[:-1]
    data = data.replace(b"\r", b"")
    if len(data) > MAX_LINE:
        raise FrameError("LONG", f"line of {len(data)} characters, at most {MAX_LINE} allowed")
    bad = next((b for b in data if b < 0x20 or b > 0x7E), None)
    if bad is not None:
        raise FrameError("CHAR", f"byte 0x{bad:02X} is not printable ASCII")
    if not data:
        return ""
    text = data.decode("ascii")
    if len(text) < 4 or text[-3] != "*":
        raise FrameError("FRAME", f"{text!r} does not end with '*HH'")
    hex_digits = text[-2:]
    if not all(ch in "0123456789abcdefABCDEF" for ch in hex_digits):
        raise FrameError("FRAME", f"checksum {hex_digits!r} is not two hex digits")
    body = text[:-3]
    if "*" in body:
        raise FrameError("FRAME", f"{text!r} holds more than one '*'")
    expected = checksum(body)
    if int(hex_digits, 16) != expected:
        raise FrameError(
            "CKSUM", f"checksum {hex_digits.upper()} of {body!r} should be {expected:02X}"
        )
    return body


def _is_uint(field: str, max_digits: int) -> bool:
    return 1 <= len(field) <= max_digits and all(ch in _DIGITS for ch in field)


def parse_command(body: str) -> Command:
    """Parse a command body as the hand does.

    The checks run in the hand's order: the command name (``CMD``), the sequence number and the
    field count and digits (``ARGS``), the angle range (``RANGE``).  Every error carries the
    sequence number when the second field is one (1-3 digits), whatever else is wrong.

    Raises
    ------
    FrameError
        ``CMD`` for an unknown command, ``ARGS`` for a missing sequence number or wrong fields,
        ``RANGE`` for angles > 180.
    """
    fields = body.split(",")
    name = fields[0]
    seq = int(fields[1]) if len(fields) > 1 and _is_uint(fields[1], 3) else None
    if name not in _COMMANDS:
        raise FrameError("CMD", f"unknown command {name!r}", seq)
    if seq is None:
        raise FrameError(
            "ARGS", f"{body!r} has no sequence number (1-3 digits after {name + ','!r})"
        )
    rest = fields[2:]
    if name != "S":
        if rest:
            raise FrameError("ARGS", f"command {name} takes only a sequence number: {body!r}", seq)
        return Command(name, seq)
    if len(rest) != N_FINGERS or not all(_is_uint(f, 3) for f in rest):
        raise FrameError(
            "ARGS", f"S needs a sequence number and {N_FINGERS} angles of 1-3 digits: {body!r}",
            seq,
        )
    angles = tuple(int(f) for f in rest)
    if any(a > ANGLE_MAX for a in angles):
        raise FrameError("RANGE", f"angles {angles} exceed {ANGLE_MAX} degrees", seq)
    return Command("S", seq, angles)


def parse_reply(body: str) -> Reply:
    """Parse a reply body (``OK,<kind>,<seq>,...``, ``ERR,<code>`` or ``ERR,<code>,<seq>``).

    Raises
    ------
    FrameError
        With code ``FRAME`` when the body is none of these.
    """
    parts = body.split(",")
    if parts[0] == "OK" and len(parts) >= 3 and parts[1] in _COMMANDS and _is_uint(parts[2], 3):
        return Reply(True, parts[1], int(parts[2]), tuple(parts[3:]))
    if parts[0] == "ERR" and parts[1:2] != [""] and len(parts) in (2, 3):
        if len(parts) == 2:
            return Reply(False, "", None, (parts[1],))
        if _is_uint(parts[2], 3):
            return Reply(False, "", int(parts[2]), (parts[1],))
    raise FrameError("FRAME", f"{body!r} is not a reply")


def _check_angles(angles: Sequence[int]) -> tuple[int, ...]:
    values = tuple(angles)
    if len(values) != N_FINGERS:
        raise ValueError(f"need {N_FINGERS} angles (thumb..little), got {len(values)}")
    return tuple(check_number(a, f"angle {i}", low=0, high=ANGLE_MAX, integer=True)
                 for i, a in enumerate(values))


def _check_seq(seq: int) -> int:
    return check_number(seq, "seq", low=0, high=SEQ_MODULO - 1, integer=True)


def encode_command(kind: str, seq: int, angles: Sequence[int] = ()) -> bytes:
    """Frame a command: ``P,<seq>``, ``R,<seq>``, ``L,<seq>`` or ``S,<seq>,a0,...,a4``.

    Parameters
    ----------
    kind : str
        ``"P"``, ``"R"``, ``"L"`` or ``"S"``.
    seq : int
        Sequence number, 0-999; the reply echoes it.
    angles : sequence of int
        For ``S`` only: five flexion angles, integer degrees 0-180.

    Raises
    ------
    ValueError
        For an unknown kind, a bad sequence number or bad angles.
    """
    if kind not in _COMMANDS:
        raise ValueError(f"unknown command {kind!r}; one of {', '.join(sorted(_COMMANDS))}")
    head = f"{kind},{_check_seq(seq)}"
    if kind == "S":
        return encode_frame(head + "," + ",".join(str(a) for a in _check_angles(angles)))
    if tuple(angles):
        raise ValueError(f"command {kind} takes no angles")
    return encode_frame(head)


def encode_set(angles: Sequence[int], seq: int) -> bytes:
    """Frame ``S,<seq>,a0,...,a4``: set the five flexion targets (integer degrees, 0-180)."""
    return encode_command("S", seq, angles)


def encode_read(seq: int) -> bytes:
    """Frame ``R,<seq>``: read the current finger angles and flags."""
    return encode_command("R", seq)


def encode_ping(seq: int) -> bytes:
    """Frame ``P,<seq>``: ping, answered with the device id and firmware version."""
    return encode_command("P", seq)


def encode_limits(seq: int) -> bytes:
    """Frame ``L,<seq>``: read the per-finger safe ranges."""
    return encode_command("L", seq)
