"""Fixtures: a ROB0142 emulator on a pseudo-terminal and a driver connected to it."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from shared_control.hardware import ManualClock, Rob0142, Rob0142Emulator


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
