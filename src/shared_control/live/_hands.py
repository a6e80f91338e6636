"""The hands a live session drives: none (decisions printed), the ROB0142, the MuJoCo hand.

Every hand takes one actuation per frame through :meth:`send`, which never blocks the frame
loop for long: the ROB0142 is driven from a thread of its own that always sends the newest
actuation (a hand that stops answering delays nothing but itself), and :meth:`safe` sends the
profile's safe actuation (the driver maps a relative one such as ``hold`` to the firmware's
relax posture after a lost link).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

import gymnasium

from shared_control.hardware import Rob0142
from shared_control.sim import ENV_ID, ClosedLoopEnv

__all__ = ["NoHand", "Rob0142Hand", "SimHand", "make_hand"]


class NoHand:
    """No hand: the decisions are printed (every ``every``-th frame).

    Parameters
    ----------
    out : file, optional
        Where the lines go (standard output).
    every : int
        Print every N-th decision.
    """

    name = "none"

    def __init__(self, out: TextIO | None = None, every: int = 1) -> None:
        self.out = out or sys.stdout
        self.every = max(1, int(every))
        self.errors = 0
        self.last_command_s: float | None = None
        self.truth: str | None = None  # the frame's label, when a truth stream is read

    def send(self, actuation: str, decision: Any = None) -> None:
        """Print the decision of the frame (and its label, when known)."""
        self.last_command_s = time.perf_counter()
        d = decision
        if d is None or d.frame % self.every:
            return
        line = (f"{d.frame:6d} {d.timestamp_s or 0.0:8.2f}s adl={d.adl}({d.adl_confidence:.2f}) "
                f"now={d.subtask}({d.intent_confidence:.2f}) force={d.force_state} "
                f"act={actuation}({d.recall_confidence:.2f})")
        if d.safe:
            line += f" SAFE({d.reason})"
        if self.truth is not None:
            line += f" | true {self.truth}"
        print(line, file=self.out, flush=True)

    def safe(self, actuation: str) -> None:
        """Nothing to move."""

    def force_state(self) -> str | None:
        """No sensing."""
        return None

    def close(self) -> None:
        """Nothing to release."""


class Rob0142Hand:
    """The ROB0142 through :class:`shared_control.hardware.Rob0142`, from a thread of its own.

    The frame loop hands over the newest actuation; the thread sends it (and re-sends it as a
    keep-alive every frame when nothing new came), so a slow or silent hand never holds up the
    controller or the recording. Failures are counted and reported through ``on_error``; the
    driver reconnects by itself and commands the safe posture first when the hand answers again.

    Parameters
    ----------
    port : str
        Serial port or pyserial URL.
    profile : Profile
        The model's profile (actuations, safe actuation).
    period_s : float
        The frame period: the longest the thread waits before a keep-alive.
    on_error : callable, optional
        ``on_error(message)`` on the first failure of a run of failures and on recovery.
    driver : Rob0142, optional
        An opened driver (tests); otherwise one is made and connected on ``port``.
    """

    name = "rob0142"

    def __init__(self, port: str, profile: Any, period_s: float = 0.05,
                 on_error: Callable[[str], None] | None = None, driver: Any = None,
                 timeout_s: float = 0.05) -> None:
        self.driver = driver if driver is not None else Rob0142(
            port, profile=profile, timeout_s=timeout_s, retries=1)
        self.safe_actuation = profile.safe_actuation
        self.period_s = float(period_s)
        self.on_error = on_error or (lambda _m: None)
        self.errors = 0
        self.failing = False
        self.last_command_s: float | None = None
        self.sent: list[tuple[int, float]] = []  # (frame, time the hand confirmed), for timing
        self._pending: tuple[str, int] | None = None
        self._cv = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="rob0142", daemon=True)
        self._thread.start()

    def send(self, actuation: str, decision: Any = None) -> None:
        """Hand over the newest actuation (does not wait for the hand)."""
        with self._cv:
            self._pending = (actuation, -1 if decision is None else decision.frame)
            self._cv.notify()

    def safe(self, actuation: str | None = None) -> None:
        """Send the safe actuation next."""
        self.send(actuation or self.safe_actuation)

    def force_state(self) -> str | None:
        """The ROB0142 has no force sensing."""
        return None

    def _run(self) -> None:
        last: str | None = None
        while True:
            with self._cv:
                if self._pending is None and not self._stop:
                    self._cv.wait(self.period_s)
                if self._stop:
                    return
                job, self._pending = self._pending, None
            try:
                if job is not None:
                    name, frame = job
                    self.driver.actuate(name)
                    last = name
                    self.last_command_s = time.perf_counter()
                    if frame >= 0:
                        self.sent.append((frame, self.last_command_s))
                elif last is not None:
                    self.driver.keepalive()
                if self.failing:
                    self.failing = False
                    self.on_error("the hand answers again (safe posture sent first)")
            except Exception as exc:  # a lost link: counted, the driver reconnects later
                self.errors += 1
                if not self.failing:
                    self.failing = True
                    self.on_error(f"the hand does not answer ({type(exc).__name__}: {exc})")
                time.sleep(self.period_s)

    def close(self) -> None:
        """Stop the thread, then send the safe posture and close the port (best effort)."""
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=5.0)
        try:
            self.driver.close()  # commands the safe posture first
        except Exception:
            pass


def _open_window(env: Any) -> Any:
    """MuJoCo's passive viewer on the scene when there is a display, else None (offscreen).

    A viewer that cannot open (no OpenGL, a headless backend) is said once on standard error;
    the session goes on offscreen.
    """
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return None
    try:
        import mujoco.viewer

        base = env.unwrapped
        return mujoco.viewer.launch_passive(base.model, base.data)
    except Exception as exc:  # any failure to open a window leaves the hand offscreen
        print(f"live: no simulator window ({type(exc).__name__}: {exc}); offscreen",
              file=sys.stderr)
        return None


class SimHand:
    """The simulated Shadow hand (MuJoCo); its contacts give the force state.

    Every frame drives the actuation for one 50 ms frame (5 steps of 10 ms). With a display
    (``DISPLAY`` or ``WAYLAND_DISPLAY`` set) the scene is shown in MuJoCo's viewer window,
    updated every frame; without one it runs offscreen.

    Parameters
    ----------
    adl : str
        The ADL whose object is on the table.
    period_s : float
        The frame period, seconds.
    window : bool
        Open the viewer window when there is a display.
    """

    name = "sim"

    def __init__(self, adl: str, period_s: float = 0.05, window: bool = True) -> None:
        self.env = ClosedLoopEnv(gymnasium.make(ENV_ID, adl=adl, render_mode="rgb_array",
                                                max_episode_steps=10**9))
        self.env.reset(seed=0, options={"adl": adl})
        self.n_steps = max(1, round(period_s / self.env.control_dt_s))
        self.errors = 0
        self.last_command_s: float | None = None
        self.window = _open_window(self.env) if window else None

    def send(self, actuation: str, decision: Any = None) -> None:
        """Drive ``actuation`` for one frame."""
        name = actuation if actuation in self.env.actuations else "hold"
        self.env.actuate(name, n_steps=self.n_steps)
        self.last_command_s = time.perf_counter()
        if self.window is not None and self.window.is_running():
            self.window.sync()

    def safe(self, actuation: str) -> None:
        """Drive the safe actuation for one frame."""
        self.send(actuation)

    def force_state(self) -> str | None:
        """The force state the simulation detected in the last frame."""
        return self.env.force_state

    def image(self) -> Any:
        """An RGB picture of the scene (for the view)."""
        return self.env.render_image()

    def close(self) -> None:
        """Close the window and the simulation."""
        if self.window is not None:
            self.window.close()
        self.env.close()


def make_hand(spec: str, profile: Any, period_s: float, adl: str,
              on_error: Callable[[str], None] | None = None, every: int = 1) -> Any:
    """The hand named by ``--hand``: ``none``, ``sim`` or ``rob0142:PORT``.

    Raises
    ------
    ValueError
        For any other value.
    """
    if spec == "none":
        return NoHand(every=every)
    if spec == "sim":
        return SimHand(adl, period_s)
    if spec.startswith("rob0142:") and len(spec) > len("rob0142:"):
        return Rob0142Hand(spec[len("rob0142:"):], profile, period_s, on_error)
    raise ValueError(f"--hand {spec!r}: expected none, sim or rob0142:PORT")
