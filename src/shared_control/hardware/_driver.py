"""Serial driver of the DFRobot ROB0142 hand running ``firmware/rob0142/rob0142.ino``."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import serial

from shared_control._numbers import check_number
from shared_control.data import FINGERS, HandPosture, HandState, resolve_postures
from shared_control.errors import HardwareError, ProfileError, UnknownLabelError
from shared_control.hardware._link import (
    _IO_ERRORS,
    LinkStats,
    _pairs,
    _RejectedError,
    _Retry,
    _SerialExchange,
)
from shared_control.hardware._postures import (
    DEFAULT_LIMITS,
    RELAX_ANGLES,
    angles_to_flexion,
    flexion_to_angles,
)
from shared_control.hardware._protocol import (
    ANGLE_MAX,
    FLAG_MOVING,
    FLAG_RELAXED,
    N_FINGERS,
    SEQ_MODULO,
    Reply,
)

__all__ = ["HandStatus", "LinkStats", "Rob0142"]


class _ProfileLike(Protocol):
    @property
    def actuations(self) -> tuple[str, ...]: ...

    @property
    def safe_actuation(self) -> str: ...


@dataclass(frozen=True)
class HandStatus:
    """What the hand reports (``R``).

    Attributes
    ----------
    angles : tuple of int
        Current flexion per finger, degrees (thumb, index, middle, ring, little); the slewed
        position the servos are being driven to, not a measured one (the servos have no
        feedback wire).
    relaxed : bool
        The hand holds its relax posture because no ``S`` arrived since boot or since the
        500 ms watchdog fired.
    moving : bool
        At least one finger has not reached its target yet.
    """

    angles: tuple[int, ...]
    relaxed: bool
    moving: bool


class Rob0142(_SerialExchange):
    """Drive a ROB0142 hand over a serial port.

    Each actuation of the profile is a posture of the shared truth
    (:data:`shared_control.data.DEFAULT_POSTURES`, with the user's overrides) or a relative
    actuation, whose meaning :meth:`shared_control.data.PostureTable.step` defines; the driver
    maps the resulting five digit flexions to the fingers' calibrated angle ranges (the hand's
    ``L`` reply; the wrist fields have no servo here).  :meth:`actuate` sends them,
    :meth:`keepalive` re-sends the last command so that the firmware's 500 ms watchdog does not
    relax the hand.  Call one of them every controller
    frame (20 Hz): any gap longer than 0.5 s relaxes the hand.

    Every command carries a sequence number that its reply echoes: a reply to another command
    (one that arrives after its own exchange timed out) is discarded, so :attr:`targets` is only
    ever what the hand confirmed for the driver's latest command.  Every exchange is retried on
    timeouts and damaged frames (all commands are idempotent, so a resend is harmless).  When
    all attempts of a call fail the link is marked down and
    :class:`~shared_control.errors.HardwareError` is raised; later calls reopen the port (at
    most once per backoff period, which doubles up to ``max_backoff_s``) and, once the hand
    answers again, first command the safe posture (the profile's ``safe_actuation``) before
    doing what was asked.  While the link is down the firmware's watchdog has relaxed the hand.

    Parameters
    ----------
    port : str
        A device path (``/dev/ttyACM0``, ``COM3``, a pty) or a pyserial URL (``socket://``,
        ``rfc2217://``, ``loop://``); opened with :func:`serial.serial_for_url`.
    baudrate : int
        115200 for the shipped firmware.
    timeout_s : float
        Seconds to wait for each reply.
    profile : Profile, optional
        Supplies the actuation vocabulary (``profile.actuations``) and the safe posture
        (``profile.safe_actuation``); the 19 default actuations and ``"relax"`` otherwise.
        The safe posture is commanded on connection, after a lost link comes back and on
        :meth:`close`; when the safe actuation is relative (``hold``, as in the paper's
        profile) or moves no finger, the firmware's relax posture is used instead.
    postures : mapping, optional
        Posture overrides in the format of :func:`shared_control.data.resolve_postures`
        (normalised, e.g. ``{"my_grip": {"thumb": 0.6, "index": 0.8, ...}}``, a list of the
        five digit flexions, or ``"tighten_grip"``); :func:`shared_control.data.load_postures`
        reads them from TOML.
    retries : int
        Resends per call after the first attempt.
    backoff_s, max_backoff_s : float
        Pause before the first resend / reconnection attempt, doubled each time up to
        ``max_backoff_s``.
    boot_wait_s : float
        Pause after opening the port.  Opening the port of an Arduino Uno/Nano resets it (DTR)
        and its bootloader ignores serial input for about 2 s: use 2.0 there.
    connect : bool
        Open the port, ping the hand and command the safe posture now (raising
        :class:`HardwareError` when it does not answer).  When false, the first call does it.
    safe_on_close : bool
        Command the safe posture (best effort) in :meth:`close`.

    Raises
    ------
    UnknownLabelError
        When an actuation of the profile has no posture.
    ProfileError
        When the safe actuation is not one of the actuations, or an override is malformed.
    HardwareError
        When ``connect`` is true and the hand does not answer.
    """

    def __init__(
        self,
        port: str | os.PathLike[str],
        baudrate: int = 115200,
        timeout_s: float = 0.2,
        profile: _ProfileLike | None = None,
        postures: Mapping[str, Any] | None = None,
        *,
        retries: int = 2,
        backoff_s: float = 0.05,
        max_backoff_s: float = 2.0,
        boot_wait_s: float = 0.0,
        connect: bool = True,
        safe_on_close: bool = True,
    ) -> None:
        self.timeout_s = check_number(timeout_s, "timeout_s", low=0.0, low_open=True)
        self.retries = check_number(retries, "retries", low=0, integer=True)
        self.backoff_s = check_number(backoff_s, "backoff_s", low=0.0)
        # at least backoff_s: the backoff doubles from backoff_s up to max_backoff_s
        self.max_backoff_s = check_number(max_backoff_s, "max_backoff_s", low=self.backoff_s)
        self.port = os.fspath(port)
        self.baudrate = int(baudrate)
        self.boot_wait_s = float(boot_wait_s)
        self.safe_on_close = bool(safe_on_close)

        names = None if profile is None else tuple(profile.actuations)
        self.postures = resolve_postures(names, postures)
        self.actuations: tuple[str, ...] = tuple(self.postures)
        self.safe_actuation: str = "relax" if profile is None else profile.safe_actuation
        if self.safe_actuation not in self.postures:
            raise ProfileError(
                f"safe_actuation {self.safe_actuation!r} is not one of the actuations"
            )
        safe = self.postures[self.safe_actuation]
        # A relative actuation (the paper's safe actuation is "hold") cannot be the posture to
        # resume from: after a link loss "hold" would re-close a grip the watchdog has already
        # released.  The firmware's own relax posture is then the safe one.
        self._safe_is_relax = not (isinstance(safe, HandPosture) and safe.moves_fingers)

        self.stats = LinkStats()
        self.firmware_version: str | None = None
        self.last_error: BaseException | None = None
        self._lock = threading.RLock()
        self._serial: serial.SerialBase | None = None
        self._link_up = False
        self._closed = False
        self._restore_failures = 0
        self._next_restore_at = 0.0
        self.hand_limits: tuple[tuple[int, int], ...] | None = None
        self._seq = int.from_bytes(os.urandom(2), "big") % SEQ_MODULO
        self._targets: tuple[int, ...] | None = None
        self._state: HandState | None = None  # the posture state the hand confirmed last
        self._last_set: tuple[int, ...] | None = None
        self._last_actuation: str | None = None
        if connect:
            self.connect()

    # -- public API ------------------------------------------------------------------------

    @property
    def link_up(self) -> bool:
        """Whether the last exchange with the hand succeeded."""
        return self._link_up

    @property
    def targets(self) -> tuple[int, ...] | None:
        """The flexion targets the hand confirmed for the driver's latest ``S`` (after its
        clamping), degrees; ``None`` when that command was not confirmed or the link is down.

        ``hold`` and ``tighten_grip`` start from the posture state behind them."""
        return self._targets

    @property
    def safe_angles(self) -> tuple[int, ...]:
        """The safe posture in degrees: the firmware's relax posture when the safe actuation
        is relative, else its posture mapped to the fingers' ranges."""
        if self._safe_is_relax:
            return RELAX_ANGLES
        return self._angles(self._safe_state().posture)

    def angles_of(self, name: str) -> tuple[int, ...]:
        """The angles :meth:`actuate` would command for ``name`` now, without sending them.

        Raises
        ------
        UnknownLabelError
            When ``name`` is not an actuation of the profile.
        """
        with self._lock:
            state = self._state if self._state is not None else self._safe_state()
            return self._angles(self.postures.step(state, name).posture)

    @property
    def last_actuation(self) -> str | None:
        """The name given to the last successful :meth:`actuate` (``None`` after a restore)."""
        return self._last_actuation

    def connect(self) -> None:
        """(Re)open the port, ping the hand and command the safe posture.

        Raises
        ------
        HardwareError
            When the port cannot be opened or the hand does not answer.
        """
        with self._lock:
            self._closed = False
            self._close_port()
            self._link_up = False
            try:
                self._bring_up(attempts=self.retries + 1)
            except HardwareError:
                self._schedule_restore()
                self._close_port()
                raise

    def reconnect(self, port: str | os.PathLike[str] | None = None) -> None:
        """Reconnect now, ignoring the backoff, optionally to a different ``port``."""
        with self._lock:
            if port is not None:
                self.port = os.fspath(port)
            self.connect()

    def close(self) -> None:
        """Command the safe posture (when ``safe_on_close`` and the link is up), close the port.

        Later calls raise :class:`HardwareError` until :meth:`connect` is called.
        """
        with self._lock:
            if self._closed:
                return
            if self.safe_on_close and self._link_up and self._serial is not None:
                try:
                    self._exchange("S", self.safe_angles)
                except (HardwareError, _Retry, *_IO_ERRORS):
                    pass  # the firmware watchdog relaxes the hand 0.5 s after we stop anyway
            self._close_port()
            self._link_up = False
            self._closed = True

    def __enter__(self) -> Rob0142:
        """The driver itself (already connected unless made with ``connect=False``)."""
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def ping(self) -> str:
        """Ask the hand who it is; returns the firmware version (e.g. ``"1.0"``)."""
        reply = self._request("P")
        return reply.fields[1]

    def read_angles(self) -> tuple[int, ...]:
        """Current finger flexion angles, degrees (thumb, index, middle, ring, little)."""
        return self.status().angles

    def status(self) -> HandStatus:
        """Angles and state flags reported by the hand."""
        values = self._request("R").ints(N_FINGERS + 1)
        flags = values[-1]
        return HandStatus(
            values[:N_FINGERS],
            relaxed=bool(flags & FLAG_RELAXED),
            moving=bool(flags & FLAG_MOVING),
        )

    def limits(self) -> tuple[tuple[int, int], ...]:
        """The safe (min, max) flexion range of each finger, degrees, as set in the firmware."""
        return _pairs(self._request("L").ints(2 * N_FINGERS))

    def set_angles(self, angles: Sequence[float]) -> tuple[int, ...]:
        """Command five flexion angles (degrees, 0-180, rounded to integers).

        Returns
        -------
        tuple of int
            The targets the hand accepted, after clamping to each finger's safe range.  They
            become the grip in force that ``hold``, ``tighten_grip`` and ``release`` act on.
        """
        with self._lock:
            out = self._set(_as_angles(angles))
            flexion = angles_to_flexion(out, self._limits())
            grip = self.postures.start(HandPosture(**dict(zip(FINGERS, flexion, strict=True))))
            self._state = HandState(grip.posture, grip.posture)
            self._last_actuation = None
            return out

    def actuate(self, name: str) -> tuple[int, ...]:
        """Perform actuation ``name`` of the profile.

        The posture state the hand confirmed last goes through
        :meth:`shared_control.data.PostureTable.step`: a grip sends its angles; ``hold`` and
        the wrist motions (the ROB0142 has no wrist) re-send the confirmed posture;
        ``tighten_grip`` closes the engaged fingers of the grip in force one step further (at
        most :data:`shared_control.data.TIGHTEN_MAX_STEPS`); ``release`` opens the fingers.
        The state advances only when the hand confirms the command.

        Returns
        -------
        tuple of int
            The targets the hand accepted.

        Raises
        ------
        UnknownLabelError
            When ``name`` is not an actuation of the profile.
        HardwareError
            When the hand cannot be reached.
        """
        if name not in self.postures:
            raise UnknownLabelError(
                f"unknown actuation {name!r}; known: {', '.join(self.actuations)}"
            )
        with self._lock:
            self._ensure_link()  # a restore resets the state to the safe posture first
            state = self._state if self._state is not None else self._safe_state()
            new = self.postures.step(state, name)
            out = self._set(self._angles(new.posture))
            self._state = new
            self._last_actuation = name
            return out

    def keepalive(self) -> None:
        """Re-send the last command (a ping before any) to feed the firmware's watchdog.

        Call it on every controller frame that does not actuate (20 Hz); the hand relaxes when
        it hears no valid command for 0.5 s.  Re-sending the last ``S`` also restores the
        commanded posture if the watchdog had fired during a pause.
        """
        with self._lock:
            if self._last_set is None:
                self.ping()
            else:
                self._set(self._last_set)

    # -- internals -------------------------------------------------------------------------

    def _set(self, angles: tuple[int, ...]) -> tuple[int, ...]:
        with self._lock:
            try:
                reply = self._request("S", angles)
            except _RejectedError:
                raise  # refused: the hand kept its targets
            except HardwareError:
                self._targets = None  # the hand may or may not have taken it: unknown
                self._state = None
                raise
            self._last_set = angles
            self._targets = reply.ints(N_FINGERS)
            return self._targets

    def _request(self, kind: str, angles: tuple[int, ...] = ()) -> Reply:
        with self._lock:
            self._ensure_link()
            try:
                return self._attempts(kind, angles, self.retries + 1)
            except _RejectedError:
                raise
            except HardwareError as exc:
                self._link_down(exc)
                raise

    def _ensure_link(self) -> None:
        if self._closed:
            raise HardwareError(f"ROB0142 on {self.port} is closed; call connect()")
        if self._link_up:
            return
        wait = self._next_restore_at - time.monotonic()
        if wait > 0:
            raise HardwareError(
                f"ROB0142 link on {self.port} is down ({self.last_error}); "
                f"next reconnection attempt in {wait:.2f} s"
            )
        try:
            # One attempt only: while the link is down each call stalls for at most one
            # timeout, and the backoff keeps most calls from paying even that.
            self._bring_up(attempts=1)
        except HardwareError:
            self._schedule_restore()
            self._close_port()
            raise
        self.stats.reconnects += 1

    def _bring_up(self, attempts: int) -> None:
        """Open the port, check it is a ROB0142, command the safe posture."""
        self._open_port()
        if self.boot_wait_s > 0:
            time.sleep(self.boot_wait_s)
        reply = self._attempts("P", (), attempts)
        self.firmware_version = reply.fields[1]
        reply = self._attempts("L", (), attempts)
        self.hand_limits = _pairs(reply.ints(2 * N_FINGERS))
        safe = self.safe_angles  # mapped to the limits the hand just reported
        reply = self._attempts("S", safe, attempts)
        self._targets = reply.ints(N_FINGERS)
        self._state = self._safe_state()
        self._last_set = safe
        self._last_actuation = None
        self._link_up = True
        self._restore_failures = 0
        self._next_restore_at = 0.0

    def _schedule_restore(self) -> None:
        delay = min(self.backoff_s * 2**self._restore_failures, self.max_backoff_s)
        self._restore_failures += 1
        self._next_restore_at = time.monotonic() + delay

    def _link_down(self, exc: BaseException) -> None:
        if self._link_up:
            self.stats.link_losses += 1
        self._link_up = False
        self._targets = None
        self._state = None
        self.last_error = exc
        self._close_port()
        self._next_restore_at = 0.0  # the next call may try to reconnect straight away

    def _limits(self) -> tuple[tuple[int, int], ...]:
        """The fingers' calibrated ranges: the hand's own (``L``) once connected."""
        return self.hand_limits if self.hand_limits is not None else DEFAULT_LIMITS

    def _angles(self, posture: HandPosture) -> tuple[int, ...]:
        flexion = tuple(0.0 if f is None else f for f in posture.flexion)
        return flexion_to_angles(flexion, self._limits())

    def _safe_state(self) -> HandState:
        """The state after commanding the safe posture (see :attr:`safe_angles`)."""
        flexion = angles_to_flexion(RELAX_ANGLES, self._limits())
        base = self.postures.start(HandPosture(**dict(zip(FINGERS, flexion, strict=True))))
        return base if self._safe_is_relax else self.postures.step(base, self.safe_actuation)

def _as_angles(angles: Sequence[float]) -> tuple[int, ...]:
    try:
        values = list(angles)
    except TypeError:
        raise ValueError(f"angles must be {N_FINGERS} numbers, got {angles!r}") from None
    if len(values) != N_FINGERS:
        raise ValueError(
            f"need {N_FINGERS} angles (thumb, index, middle, ring, little), got {len(values)}"
        )
    # degrees of flexion
    return tuple(round(check_number(a, f"angle {i}", low=0.0, high=ANGLE_MAX))
                 for i, a in enumerate(values))
