"""Actuation on the DFRobot ROB0142 robot hand (5 finger servos, no wrist).

- :class:`Rob0142`: the serial driver (``firmware/rob0142/rob0142.ino`` on an Arduino), mapping
  the profile's actuations to finger postures, with retries, reconnection and fail-safe;
- :class:`Rob0142Emulator`: the firmware behind a pseudo-terminal, for tests and demos without
  the hand; :class:`FirmwareModel` is the same logic without I/O;
- the line protocol (:func:`encode_frame`, :func:`decode_frame`, ...) and the posture table
  (:data:`DEFAULT_POSTURES`).

See ``docs/hardware.md`` for wiring, the protocol, the posture table and safety notes.
"""

from shared_control.hardware._driver import HandStatus, LinkStats, Rob0142
from shared_control.hardware._emulator import FirmwareModel, ManualClock, Rob0142Emulator
from shared_control.hardware._postures import (
    DEFAULT_LIMITS,
    DEFAULT_POSTURES,
    FINGERS,
    HOLD,
    RELAX_ANGLES,
    TIGHTEN,
    TIGHTEN_STEP_DEG,
    resolve_postures,
    tighten,
)
from shared_control.hardware._protocol import (
    ERROR_CODES,
    MAX_LINE,
    Command,
    FrameError,
    Reply,
    checksum,
    decode_frame,
    encode_frame,
    encode_set,
    parse_command,
    parse_reply,
)

__all__ = [
    "DEFAULT_LIMITS",
    "DEFAULT_POSTURES",
    "ERROR_CODES",
    "FINGERS",
    "HOLD",
    "MAX_LINE",
    "RELAX_ANGLES",
    "TIGHTEN",
    "TIGHTEN_STEP_DEG",
    "Command",
    "FirmwareModel",
    "FrameError",
    "HandStatus",
    "LinkStats",
    "ManualClock",
    "Reply",
    "Rob0142",
    "Rob0142Emulator",
    "checksum",
    "decode_frame",
    "encode_frame",
    "encode_set",
    "parse_command",
    "parse_reply",
    "resolve_postures",
    "tighten",
]
