"""Actuation on the DFRobot ROB0142 robot hand (5 finger servos, no wrist).

- :class:`Rob0142`: the serial driver (``firmware/rob0142/rob0142.ino`` on an Arduino), mapping
  the profile's actuations (the posture truth of :mod:`shared_control.data`) to the fingers'
  calibrated angle ranges, with retries, reconnection and fail-safe;
- :class:`Rob0142Emulator`: the firmware behind a pseudo-terminal, for tests and demos without
  the hand; :class:`FirmwareModel` is the same logic without I/O;
- the line protocol, version 2 (:func:`encode_command`, :func:`decode_frame`, ...), and the
  mapping between normalised flexion and servo angles (:func:`flexion_to_angles`).

See ``docs/hardware.md`` for wiring, the protocol, the posture table and safety notes.
"""

from shared_control.hardware._driver import HandStatus, LinkStats, Rob0142
from shared_control.hardware._emulator import FirmwareModel, ManualClock, Rob0142Emulator
from shared_control.hardware._postures import (
    DEFAULT_LIMITS,
    RELAX_ANGLES,
    angles_to_flexion,
    flexion_to_angles,
)
from shared_control.hardware._protocol import (
    ERROR_CODES,
    MAX_LINE,
    PROTOCOL_VERSION,
    Command,
    FrameError,
    Reply,
    checksum,
    decode_frame,
    encode_command,
    encode_frame,
    encode_set,
    parse_command,
    parse_reply,
)

__all__ = [
    "DEFAULT_LIMITS",
    "ERROR_CODES",
    "MAX_LINE",
    "PROTOCOL_VERSION",
    "RELAX_ANGLES",
    "Command",
    "FirmwareModel",
    "FrameError",
    "HandStatus",
    "LinkStats",
    "ManualClock",
    "Reply",
    "Rob0142",
    "Rob0142Emulator",
    "angles_to_flexion",
    "checksum",
    "decode_frame",
    "encode_command",
    "encode_frame",
    "encode_set",
    "flexion_to_angles",
    "parse_command",
    "parse_reply",
]
