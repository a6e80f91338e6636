"""Stream a recorded trial through a fitted controller, frame by frame."""

from __future__ import annotations

import time
from collections.abc import Iterator

from shared_control.control._controller import SharedController
from shared_control.control._decision import Decision

__all__ = ["replay"]


def replay(controller, trial, realtime: bool = False, reset: bool = True) -> Iterator[Decision]:
    """Yield the decision for every frame of ``trial``.

    Parameters
    ----------
    controller : SharedController or ControllerSession
        A fitted controller (streamed in a new session) or a session to continue.
    trial : Trial
        The recording (``emg``, ``acc``, ``force_state``, ``frame_rate_hz``).
    realtime : bool
        Pace the frames at the trial's frame rate (sleeping between them) as a live sensor
        would; otherwise run as fast as possible.
    reset : bool
        With a session: start it afresh (empty windows) before the first frame; otherwise
        the trial follows the session's frames, one period after its last timestamp.

    Yields
    ------
    Decision
        One per frame, with ``timestamp_s`` = frame index / frame rate (after the session's
        last timestamp, when it goes on).
    """
    session = controller.session() if isinstance(controller, SharedController) else controller
    if reset:
        session.reset()
    period = 1.0 / float(trial.frame_rate_hz)
    last = session.last_timestamp_s
    t0 = 0.0 if last is None else last + period
    start = time.perf_counter()
    for i in range(trial.n_frames):
        if realtime:
            delay = start + i * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        yield session.step(trial.emg[i], trial.acc[i], str(trial.force_state[i]),
                           timestamp_s=t0 + i * period)
