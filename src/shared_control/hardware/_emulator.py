"""A software ROB0142: the firmware's behaviour in Python, served over a pseudo-terminal.

:class:`FirmwareModel` is the sketch's logic (``firmware/rob0142/protocol.h``) without I/O: feed
it bytes and a millisecond clock, get replies and finger positions.  It follows the C++ code
step for step (10 ms ticks, integer degrees, 32-bit ``millis()`` arithmetic), and a test runs
both on the same script and compares every reply byte.

:class:`Rob0142Emulator` runs a model in a thread behind a pty (POSIX only), so that the real
driver can open the pty's path with pyserial exactly as it would open ``/dev/ttyACM0``.  It can
use a :class:`ManualClock` so that tests control the watchdog and the slew without sleeping, and
it can damage or drop frames on purpose.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from shared_control._numbers import check_number
from shared_control.hardware._postures import DEFAULT_LIMITS, RELAX_ANGLES
from shared_control.hardware._protocol import (
    DEVICE_ID,
    FIRMWARE_VERSION,
    FLAG_MOVING,
    FLAG_RELAXED,
    MAX_LINE,
    N_FINGERS,
    Command,
    FrameError,
    decode_frame,
    encode_frame,
    parse_command,
)

__all__ = ["FirmwareModel", "ManualClock", "Rob0142Emulator"]

TICK_MS = 10
_MASK = 0xFFFFFFFF


def _since(later: int, earlier: int) -> int:
    """Signed 32-bit difference of two ``millis()`` readings, as ``rob::since`` computes it."""
    return ((later - earlier + 0x80000000) & _MASK) - 0x80000000


class ManualClock:
    """A clock that only moves when told to; pass it as ``clock=`` to the emulator.

    Parameters
    ----------
    start_s : float
        Initial reading, seconds.
    """

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            return self._t

    def advance(self, dt_s: float) -> None:
        """Move the clock forward by ``dt_s`` seconds (must be >= 0)."""
        dt_s = check_number(dt_s, "dt_s", low=0.0)
        with self._lock:
            self._t += dt_s


class FirmwareModel:
    """The ROB0142 sketch's protocol and motion logic, without hardware.

    Parameters
    ----------
    limits : sequence of (int, int)
        Safe (min, max) flexion per finger, degrees.
    relax : sequence of int
        Relax posture (boot and watchdog), degrees.
    step_deg : int
        Slew limit in degrees per 10 ms tick (6 = 600 deg/s = 60 degrees per 0.1 s).
    watchdog_ms : int
        Relax when no valid command arrived for this many milliseconds.
    now_ms : int
        ``millis()`` at boot.
    """

    def __init__(
        self,
        limits: Sequence[tuple[int, int]] = DEFAULT_LIMITS,
        relax: Sequence[int] = RELAX_ANGLES,
        step_deg: int = 6,
        watchdog_ms: int = 500,
        now_ms: int = 0,
    ) -> None:
        if len(limits) != N_FINGERS or len(relax) != N_FINGERS:
            raise ValueError(f"limits and relax need {N_FINGERS} entries (thumb..little)")
        for i, (lo, hi) in enumerate(limits):  # degrees, 0 <= min <= max <= 180
            low = check_number(lo, f"limits[{i}] min", low=0, high=180)
            check_number(hi, f"limits[{i}] max", low=low, high=180)
        self.step_deg = check_number(step_deg, "step_deg", low=1, integer=True)
        self.watchdog_ms = check_number(watchdog_ms, "watchdog_ms", low=1, integer=True)
        self.limits = tuple((int(lo), int(hi)) for lo, hi in limits)
        self.relax = tuple(self._clamp(i, int(a)) for i, a in enumerate(relax))
        self.positions = list(self.relax)
        self.targets = list(self.relax)
        self.relaxed = True
        self.executed: list[Command] = []
        self.rejected: list[str] = []
        now_ms &= _MASK
        self._last_tick = now_ms
        self._last_valid = now_ms
        self._line = bytearray()
        self._overflow = False

    def _clamp(self, i: int, a: int) -> int:
        lo, hi = self.limits[i]
        return min(max(a, lo), hi)

    @property
    def moving(self) -> bool:
        """Whether any finger has not reached its target."""
        return self.positions != self.targets

    def update(self, now_ms: int) -> None:
        """Advance slew and watchdog to ``now_ms`` (``millis()``, wraps at 2**32)."""
        now_ms &= _MASK
        while _since(now_ms, self._last_tick) >= TICK_MS:
            if not self.moving:
                # Nothing moves until the watchdog fires: jump over the idle ticks instead of
                # stepping through them one by one (the result is the same).
                n = _since(now_ms, self._last_tick) // TICK_MS
                if self.relaxed:
                    self._last_tick = (self._last_tick + n * TICK_MS) & _MASK
                    return
                gap = self.watchdog_ms - _since(self._last_tick, self._last_valid)
                k = max(1, -(-gap // TICK_MS))  # ticks until the one that trips
                if k > n:
                    self._last_tick = (self._last_tick + n * TICK_MS) & _MASK
                    return
                self._last_tick = (self._last_tick + (k - 1) * TICK_MS) & _MASK
            self._tick()

    def _tick(self) -> None:
        self._last_tick = (self._last_tick + TICK_MS) & _MASK
        if not self.relaxed and _since(self._last_tick, self._last_valid) >= self.watchdog_ms:
            self.targets = list(self.relax)
            self.relaxed = True
        step = self.step_deg
        for i in range(N_FINGERS):
            d = max(-step, min(step, self.targets[i] - self.positions[i]))
            self.positions[i] += d

    def feed(self, data: bytes, now_ms: int) -> list[bytes]:
        """Receive ``data`` at ``now_ms``, as one pass of the sketch's ``loop()``.

        Returns
        -------
        list of bytes
            One framed reply (ending in ``\\n``) per completed line that needs an answer.
        """
        now_ms &= _MASK
        self.update(now_ms)
        replies = []
        for b in data:
            if b == 0x0D:
                continue
            if b != 0x0A:
                if len(self._line) >= MAX_LINE:
                    self._overflow = True
                else:
                    self._line.append(b)
                continue
            reply = self._end_of_line(now_ms)
            if reply is not None:
                replies.append(reply)
        return replies

    def _end_of_line(self, now_ms: int) -> bytes | None:
        line, overflow = bytes(self._line), self._overflow
        self._line.clear()
        self._overflow = False
        try:
            if overflow:
                raise FrameError("LONG", "line overflow")
            body = decode_frame(line)
            if not body:
                return None  # an empty line only resynchronises
            cmd = parse_command(body)
        except FrameError as exc:
            self.rejected.append(exc.code)
            seq = "" if exc.seq is None else f",{exc.seq}"
            return encode_frame(f"ERR,{exc.code}{seq}")
        self.executed.append(cmd)
        return encode_frame(self._execute(cmd, now_ms))

    def _execute(self, cmd: Command, now_ms: int) -> str:
        self.update(now_ms)
        self._last_valid = now_ms
        head = f"OK,{cmd.kind},{cmd.seq}"
        if cmd.kind == "P":
            return f"{head},{DEVICE_ID},{FIRMWARE_VERSION}"
        if cmd.kind == "S":
            self.targets = [self._clamp(i, a) for i, a in enumerate(cmd.angles)]
            self.relaxed = False
            return f"{head}," + ",".join(map(str, self.targets))
        if cmd.kind == "R":
            flags = (FLAG_RELAXED if self.relaxed else 0) | (FLAG_MOVING if self.moving else 0)
            return f"{head}," + ",".join(map(str, self.positions)) + f",{flags}"
        return f"{head}," + ",".join(f"{lo},{hi}" for lo, hi in self.limits)


class Rob0142Emulator:
    """The firmware, running in a thread on the far side of a pseudo-terminal.

    Open :attr:`port` with :class:`~shared_control.hardware.Rob0142` (or any serial program).
    POSIX only (uses :func:`os.openpty`).

    Parameters
    ----------
    link : str or Path, optional
        Also make a symlink with this path to the pty, so a driver can reconnect to the same
        path after this emulator stops and another one starts with the same ``link``.
    clock : callable, optional
        Returns seconds (``time.monotonic`` by default); a :class:`ManualClock` makes the
        watchdog and slew deterministic.
    limits, relax, step_deg :
        As in :class:`FirmwareModel`.
    watchdog_s : float
        Watchdog period, seconds (0.5 on the real hand).
    reply_delay_s : float
        Seconds between executing a command and sending its reply (0 by default), as a busy
        microcontroller or a USB hub can add.  Always wall-clock time (``time.monotonic``), even
        with a :class:`ManualClock`, because it is the driver's real timeout it plays against.

    Attributes
    ----------
    mute : bool
        When true, incoming bytes are thrown away: the hand hears nothing (a broken wire or a
        hung board) and answers nothing.
    reply_delay_s : float
        May be changed while the emulator runs; applies to replies produced afterwards.
    """

    def __init__(
        self,
        link: str | os.PathLike[str] | None = None,
        clock: Callable[[], float] | None = None,
        limits: Sequence[tuple[int, int]] = DEFAULT_LIMITS,
        relax: Sequence[int] = RELAX_ANGLES,
        step_deg: int = 6,
        watchdog_s: float = 0.5,
        reply_delay_s: float = 0.0,
    ) -> None:
        self.reply_delay_s = check_number(reply_delay_s, "reply_delay_s", low=0.0)
        self.link = Path(link) if link is not None else None
        self.clock = clock if clock is not None else time.monotonic
        self._model_args = (limits, relax, step_deg, max(1, round(watchdog_s * 1000)))
        FirmwareModel(*self._model_args)  # report a bad configuration now, not in start()
        self.mute = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._slave_path: str | None = None
        self._t0 = 0.0
        self._model: FirmwareModel | None = None
        self._drop = 0
        self._corrupt_replies = 0
        self._corrupt_requests = 0
        self._corrupting_line = False
        self._delays: deque[float] = deque()
        self._outbox: deque[tuple[float, bytes]] = deque()  # (wall-clock due time, bytes)

    # -- lifecycle -------------------------------------------------------------------------

    def start(self) -> str:
        """Create the pty, boot the firmware model and serve it; returns :attr:`port`."""
        if self._thread is not None:
            raise RuntimeError("emulator already started")
        import tty  # POSIX only; imported here so the module imports everywhere

        master, slave = os.openpty()
        # Raw mode before anyone opens the slave: no echo of replies back into the master and
        # no CR/LF translation, whatever the opener does with the termios settings later.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._slave_path = os.ttyname(slave)
        if self.link is not None:
            tmp = self.link.with_name(self.link.name + ".tmp")
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            tmp.symlink_to(self._slave_path)
            tmp.replace(self.link)  # atomic, so a reconnecting driver never sees no file
        self._t0 = self.clock()
        limits, relax, step_deg, watchdog_ms = self._model_args
        self._model = FirmwareModel(limits, relax, step_deg, watchdog_ms, now_ms=0)
        self._outbox.clear()
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="rob0142-emulator", daemon=True)
        self._thread.start()
        return self.port

    def stop(self) -> None:
        """Stop serving and close the pty: an open driver sees the device disappear."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None
        if self.link is not None and self._slave_path is not None:
            with contextlib.suppress(OSError):
                if os.readlink(self.link) == self._slave_path:
                    self.link.unlink()
        # Forget the path: the kernel may give the same /dev/pts/N to the next emulator, whose
        # link a second stop() must not remove.
        self._slave_path = None

    def __enter__(self) -> Rob0142Emulator:
        if self._thread is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def port(self) -> str:
        """Path to open: the ``link`` when given, else the pty slave (``/dev/pts/N``).

        Raises ``RuntimeError`` when the emulator is not running."""
        if self._slave_path is None:
            raise RuntimeError("emulator not started")
        return str(self.link) if self.link is not None else self._slave_path

    # -- inspection and fault injection ----------------------------------------------------

    def now_ms(self) -> int:
        """The emulated ``millis()``."""
        return round((self.clock() - self._t0) * 1000) & _MASK

    def state(self) -> tuple[tuple[int, ...], tuple[int, ...], bool]:
        """``(positions, targets, relaxed)`` brought up to the current clock."""
        with self._lock:
            model = self._require_model()
            model.update(self.now_ms())
            return tuple(model.positions), tuple(model.targets), model.relaxed

    def commands(self, kind: str | None = None) -> list[Command]:
        """Every valid command executed so far (``S`` with the requested angles), in order,
        optionally only those of one ``kind``."""
        with self._lock:
            model = self._require_model()
            return [c for c in model.executed if kind is None or c.kind == kind]

    def errors(self) -> list[str]:
        """The code of every ``ERR`` reply produced so far (sent or dropped), in order."""
        with self._lock:
            return list(self._require_model().rejected)

    def drop_replies(self, n: int) -> None:
        """Execute the next ``n`` commands but send no reply (the driver times out)."""
        with self._lock:
            self._drop += n

    def corrupt_replies(self, n: int) -> None:
        """Send the next ``n`` replies with one bit flipped (the driver sees a bad frame)."""
        with self._lock:
            self._corrupt_replies += n

    def delay_replies(self, delays_s: Iterable[float]) -> None:
        """Send the next replies late: the k-th next reply ``delays_s[k]`` seconds after its
        command was executed (instead of :attr:`reply_delay_s`).

        Replies leave in order, as on a serial line: one that is due earlier waits behind a
        later one still pending.
        """
        values = [check_number(d, f"delays_s[{i}]", low=0.0) for i, d in enumerate(delays_s)]
        with self._lock:
            self._delays.extend(values)

    def corrupt_requests(self, n: int) -> None:
        """Flip one bit in each of the next ``n`` received lines (the hand answers ``ERR``)."""
        with self._lock:
            self._corrupt_requests += n

    # -- serving ---------------------------------------------------------------------------

    def _require_model(self) -> FirmwareModel:
        if self._model is None:
            raise RuntimeError("emulator not started")
        return self._model

    def _serve(self) -> None:
        master = self._master
        assert master is not None
        while not self._stop.is_set():
            wait = 0.01
            if self._outbox:
                wait = min(wait, max(0.0, self._outbox[0][0] - time.monotonic()))
            try:
                ready, _, _ = select.select([master], [], [], wait)
                data = os.read(master, 4096) if ready else b""
            except BlockingIOError:
                data = b""
            except OSError:
                return  # pty gone
            with self._lock:
                if self.mute:
                    data = b""
                data = self._damage_requests(data)
                replies = self._require_model().feed(data, self.now_ms())
                self._schedule(self._outgoing(replies))
            out = self._due()
            if out:
                with contextlib.suppress(OSError):  # a full buffer drops, as a UART would
                    os.write(master, out)

    def _schedule(self, replies: list[bytes]) -> None:
        now = time.monotonic()
        for reply in replies:
            delay = self._delays.popleft() if self._delays else self.reply_delay_s
            due = now + delay
            if self._outbox:
                due = max(due, self._outbox[-1][0])  # in order, like bytes on a wire
            self._outbox.append((due, reply))

    def _due(self) -> bytes:
        now = time.monotonic()
        out = bytearray()
        while self._outbox and self._outbox[0][0] <= now:
            out += self._outbox.popleft()[1]
        return bytes(out)

    def _damage_requests(self, data: bytes) -> bytes:
        if not self._corrupt_requests and not self._corrupting_line:
            return data
        buf = bytearray(data)
        for i, b in enumerate(buf):
            if b == 0x0A:
                self._corrupting_line = False
            elif self._corrupt_requests and not self._corrupting_line and b != 0x0D:
                buf[i] = b ^ 0x01
                self._corrupt_requests -= 1
                self._corrupting_line = True  # one flip per line
        return bytes(buf)

    def _outgoing(self, replies: list[bytes]) -> list[bytes]:
        out = []
        for reply in replies:
            if self._drop:
                self._drop -= 1
                continue
            if self._corrupt_replies:
                self._corrupt_replies -= 1
                damaged = bytearray(reply)
                damaged[1] ^= 0x01
                reply = bytes(damaged)
            out.append(reply)
        return out
