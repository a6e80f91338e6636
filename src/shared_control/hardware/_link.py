"""The request/reply half of the ROB0142 driver: the serial port, sequence numbers, retries and
the checks every reply must pass before the driver believes it.

:class:`Rob0142` (``_driver.py``) builds on :class:`_SerialExchange` with the postures, the link
state and the reconnection policy.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import serial

from shared_control.errors import HardwareError
from shared_control.hardware._protocol import (
    ANGLE_MAX,
    DEVICE_ID,
    FLAG_MOVING,
    FLAG_RELAXED,
    MAX_LINE,
    N_FINGERS,
    PROTOCOL_VERSION,
    SEQ_MODULO,
    TRANSIENT_ERRORS,
    FrameError,
    Reply,
    decode_frame,
    encode_command,
    parse_reply,
)

try:  # termios.error is what pyserial's tcflush raises on a vanished tty; it is not an OSError
    import termios

    _IO_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover - Windows
    _IO_ERRORS = (serial.SerialException, OSError)

__all__ = ["LinkStats"]


class _Retry(Exception):
    """One exchange failed in a way that resending may fix (timeout, damaged frame)."""


class _RejectedError(HardwareError):
    """The hand understood the frame and refused it (CMD/ARGS/RANGE): a bug, not a link fault,
    so it is neither retried nor a reason to mark the link down."""


@dataclass
class LinkStats:
    """Counters of the serial link since the driver was made (for logs and tests)."""

    exchanges: int = 0
    """Command/reply exchanges attempted (each retry counts)."""
    retries: int = 0
    timeouts: int = 0
    bad_replies: int = 0
    """Damaged, garbled, implausible or transient-``ERR`` replies."""
    stale_replies: int = 0
    """Replies to an earlier command (another sequence number), discarded."""
    io_errors: int = 0
    link_losses: int = 0
    reconnects: int = 0
    """Successful restorations of a lost link."""


class _SerialExchange:
    """Send one command and get the reply that answers it, with retries.

    Expects the attributes that :class:`Rob0142` sets: ``port``, ``baudrate``, ``timeout_s``,
    ``backoff_s``, ``max_backoff_s``, ``stats``, ``last_error``, ``hand_limits``, ``_serial`` and
    ``_seq`` (the last sequence number sent).
    """

    port: str
    baudrate: int
    timeout_s: float
    backoff_s: float
    max_backoff_s: float
    stats: LinkStats
    last_error: BaseException | None
    hand_limits: tuple[tuple[int, int], ...] | None
    _serial: serial.SerialBase | None
    _seq: int

    def _open_port(self) -> None:
        if self._serial is not None:
            return
        try:
            ser = serial.serial_for_url(
                self.port,
                baudrate=self.baudrate,
                timeout=self.timeout_s,
                write_timeout=self.timeout_s,
                do_not_open=True,
            )
            ser.open()
        except (*_IO_ERRORS, ValueError) as exc:
            self.stats.io_errors += 1
            self.last_error = exc
            raise HardwareError(f"cannot open ROB0142 port {self.port}: {exc}") from exc
        self._serial = ser

    def _close_port(self) -> None:
        ser, self._serial = self._serial, None
        if ser is not None:
            try:
                ser.close()
            except _IO_ERRORS:
                pass  # already gone; nothing left to release

    def _attempts(self, kind: str, angles: tuple[int, ...], attempts: int) -> Reply:
        """Up to ``attempts`` exchanges with backoff; HardwareError when all fail."""
        last: BaseException | None = None
        for attempt in range(attempts):
            if attempt:
                self.stats.retries += 1
                time.sleep(min(self.backoff_s * 2 ** (attempt - 1), self.max_backoff_s))
            try:
                self._open_port()
                return self._exchange(kind, angles)
            except _Retry as exc:
                last = exc
            except _IO_ERRORS as exc:
                self.stats.io_errors += 1
                last = exc
                self._close_port()  # reopen on the next attempt
            except _RejectedError:
                raise
            except HardwareError as exc:
                last = exc  # the port could not be reopened
        self.last_error = last
        cmd = ",".join((kind, *map(str, angles)))
        raise HardwareError(
            f"ROB0142 on {self.port}: no valid reply to {cmd!r} after {attempts} attempt(s): "
            f"{last}"
        ) from last

    def _exchange(self, kind: str, angles: tuple[int, ...] = ()) -> Reply:
        """Send one command with a fresh sequence number and wait for the reply carrying it.

        Replies with another sequence number answer an earlier, timed-out command: they are
        counted in ``stats.stale_replies`` and skipped.  Raises _Retry, _RejectedError or an
        I/O error.
        """
        ser = self._serial
        assert ser is not None
        self.stats.exchanges += 1
        self._seq = seq = (self._seq + 1) % SEQ_MODULO
        frame = encode_command(kind, seq, angles)
        # Drop replies of earlier timed-out attempts, and start with an empty line so a
        # half-sent line left in the hand's buffer cannot merge with this frame.
        ser.reset_input_buffer()
        ser.write(b"\n" + frame)
        deadline = time.monotonic() + self.timeout_s
        try:
            while True:
                line = ser.read_until(b"\n", MAX_LINE + 8)
                if not line.endswith(b"\n"):
                    if len(line) < MAX_LINE + 8:
                        self.stats.timeouts += 1
                        raise _Retry(f"timeout after {self.timeout_s} s (got {line!r})")
                    self.stats.bad_replies += 1
                    raise _Retry("reply line too long")
                try:
                    body = decode_frame(line)
                    reply = parse_reply(body) if body else None
                except FrameError as exc:
                    self.stats.bad_replies += 1
                    raise _Retry(f"bad reply {line!r}: {exc}") from exc
                if reply is not None and reply.seq is not None and reply.seq != seq:
                    self.stats.stale_replies += 1
                    reply = None
                if reply is not None:
                    return self._accept(reply, kind, seq, angles, line)
                # An empty line or another command's reply: wait for ours, in what is left of
                # this exchange's time.
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    self.stats.timeouts += 1
                    raise _Retry(f"timeout after {self.timeout_s} s")
                ser.timeout = remaining
        finally:
            if ser.timeout != self.timeout_s:
                ser.timeout = self.timeout_s

    def _accept(
        self, reply: Reply, kind: str, seq: int, angles: tuple[int, ...], line: bytes
    ) -> Reply:
        """Check the reply that carries our sequence number (or an ``ERR`` without one)."""
        if not reply.ok:
            if reply.error in TRANSIENT_ERRORS:
                self.stats.bad_replies += 1
                raise _Retry(f"hand received a damaged frame: ERR,{reply.error}")
            if reply.seq is None:
                raise _RejectedError(
                    f"ROB0142 could not read the sequence number of {kind},{seq}: ERR,"
                    f"{reply.error}; its firmware does not speak protocol {PROTOCOL_VERSION} "
                    "(flash firmware/rob0142)"
                )
            raise _RejectedError(
                f"ROB0142 rejected {kind},{seq}: ERR,{reply.error} (a driver/firmware "
                "mismatch, not a link fault)"
            )
        try:
            if reply.kind != kind:
                raise FrameError("ARGS", f"{kind},{seq} answered as {reply.kind}")
            self._check_reply(reply, angles)
        except FrameError as exc:
            self.stats.bad_replies += 1
            raise _Retry(f"bad reply {line!r}: {exc}") from exc
        return reply

    def _check_reply(self, reply: Reply, sent: tuple[int, ...]) -> None:
        """Check the fields of a reply; FrameError when they are not what the hand can say."""
        limits = self.hand_limits or ((0, ANGLE_MAX),) * N_FINGERS
        if reply.kind == "P":
            if len(reply.fields) != 2 or reply.fields[0] != DEVICE_ID:
                raise FrameError("ARGS", f"ping answered by {reply.fields!r}, not a {DEVICE_ID}")
            major = reply.fields[1].partition(".")[0]
            if major != str(PROTOCOL_VERSION):
                raise _RejectedError(
                    f"ROB0142 firmware {reply.fields[1]} speaks protocol {major}, this driver "
                    f"protocol {PROTOCOL_VERSION}"
                )
        elif reply.kind == "S":
            got = reply.ints(N_FINGERS)
            want = tuple(min(max(a, lo), hi) for a, (lo, hi) in zip(sent, limits, strict=True))
            if got != want:
                raise FrameError(
                    "ARGS",
                    f"targets {got} are not {sent} clamped to the hand's ranges {limits}",
                )
        elif reply.kind == "R":
            *angles, flags = reply.ints(N_FINGERS + 1)
            if not _within(angles, limits) or flags > FLAG_RELAXED | FLAG_MOVING:
                raise FrameError(
                    "ARGS", f"status {reply.fields} is outside the hand's ranges {limits}"
                )
        else:
            pairs = _pairs(reply.ints(2 * N_FINGERS))
            if not all(0 <= lo <= hi <= ANGLE_MAX for lo, hi in pairs):
                raise FrameError("ARGS", f"limits {pairs} are not 0 <= min <= max <= 180")


def _pairs(values: Sequence[int]) -> tuple[tuple[int, int], ...]:
    return tuple((values[2 * i], values[2 * i + 1]) for i in range(len(values) // 2))


def _within(angles: Sequence[int], limits: Sequence[tuple[int, int]]) -> bool:
    return all(lo <= a <= hi for a, (lo, hi) in zip(angles, limits, strict=True))
