"""Fixtures: a ROB0142 emulator on a pseudo-terminal and a driver connected to it."""

from __future__ import annotations

import contextlib
import os
import select
import threading
from collections.abc import Callable, Iterator

import pytest

from shared_control.hardware import ManualClock, Rob0142, Rob0142Emulator, encode_frame


@pytest.fixture
def clock() -> ManualClock:
    return ManualClock()


@pytest.fixture
def emulator(clock: ManualClock) -> Iterator[Rob0142Emulator]:
    """An emulator on a manual clock: time, hence slew and watchdog, only move when told."""
    with Rob0142Emulator(clock=clock) as emu:
        yield emu


@pytest.fixture
def hand(emulator: Rob0142Emulator) -> Iterator[Rob0142]:
    # Generous timeout: the tests run on a loaded 2-core machine, and no test here measures it.
    with Rob0142(emulator.port, timeout_s=2.0) as h:
        yield h


class ScriptedHand:
    """A pty whose far end answers each received frame body with ``answer(body)``.

    ``answer`` returns the reply body to frame (checksum added), raw bytes to send as they
    are, or ``None`` for no reply.  For replies the real firmware never sends.
    """

    def __init__(self, answer: Callable[[str], str | bytes | None]) -> None:
        import tty

        self.answer = answer
        self.received: list[str] = []
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        buf = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.01)
            if not ready:
                continue
            try:
                buf += os.read(self._master, 4096)
            except OSError:
                return
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                body = line.decode("ascii", "replace").partition("*")[0]
                if not body:
                    continue
                self.received.append(body)
                out = self.answer(body)
                if isinstance(out, str):
                    out = encode_frame(out)
                if out:
                    os.write(self._master, out)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)


@pytest.fixture
def scripted_hand() -> Iterator[Callable[[Callable[[str], str | bytes | None]], ScriptedHand]]:
    """Factory of :class:`ScriptedHand` devices, closed after the test."""
    made: list[ScriptedHand] = []

    def make(answer: Callable[[str], str | bytes | None]) -> ScriptedHand:
        made.append(ScriptedHand(answer))
        return made[-1]

    yield make
    for device in made:
        device.close()
