"""Progress of long runs: rich bars in a terminal, plain timestamped lines in a log.

- :class:`StageProgress`: a run of stages (the main job), each with the folds its experiment
  runs through joblib, with an estimate of the time left;
- :func:`step_progress`: a ``progress(stage, done, total)`` callback for a call that reports its
  steps (``SharedController.fit``);
- :func:`activity`: a spinner (terminal) or start / heartbeat / end lines (log) for a call that
  reports nothing.

Progress goes to standard error (:func:`progress_console`), results to standard output
(:func:`make_console`). When standard error is not a terminal, a log gets a line at least every
:data:`LOG_INTERVAL_S` seconds while folds complete.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator

from joblib import Parallel
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["LOG_INTERVAL_S", "StageProgress", "activity", "make_console", "progress_console",
           "step_progress"]

#: Seconds between two plain progress lines (when the output is not a terminal).
LOG_INTERVAL_S = 10.0


def make_console():
    """A rich console on standard output for the results (plain text when not a terminal)."""
    console = Console(highlight=False)
    # a log or a pipe gets rich's 80 columns by default: too narrow for the summary table
    return console if console.is_terminal else Console(highlight=False, width=120)


def progress_console():
    """A rich console on standard error for progress (bars in a terminal, else lines)."""
    return Console(stderr=True, highlight=False)


def _clock(seconds: float) -> str:
    s = round(max(seconds, 0.0))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


def _stamp() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S")


@contextlib.contextmanager
def _count_folds(on_fold: Callable[[int, int], None]) -> Iterator[None]:
    """Report ``(done, total)`` after each task of every top-level ``joblib.Parallel`` call.

    The experiments run their folds through ``Parallel(n_jobs)(delayed(f)(...) for ...)``;
    ``Parallel.__call__`` is wrapped to count the tasks of a call (its iterable is
    materialised first) and ``Parallel.print_progress``, which joblib calls after every
    completed task with ``n_completed_tasks`` up to date, to forward the count. Nested calls
    are left alone. Without these two methods (another joblib) only the stages are reported.
    """
    if not callable(getattr(Parallel, "print_progress", None)):
        yield
        return
    orig_call, orig_progress = Parallel.__call__, Parallel.print_progress
    bases: dict[int, int] = {}
    totals = {"total": 0, "depth": 0}
    lock = threading.Lock()

    def call(self, iterable):
        if totals["depth"]:
            return orig_call(self, iterable)
        tasks = list(iterable)
        with lock:
            bases[id(self)] = totals["total"]
            totals["total"] += len(tasks)
        on_fold(bases[id(self)], totals["total"])
        totals["depth"] += 1
        try:
            return orig_call(self, tasks)
        finally:
            totals["depth"] -= 1
            bases.pop(id(self), None)

    def progress(self):
        base = bases.get(id(self))
        if base is not None:
            done = base + int(getattr(self, "n_completed_tasks", 0))
            on_fold(min(done, totals["total"]), totals["total"])
        return orig_progress(self)

    Parallel.__call__, Parallel.print_progress = call, progress
    try:
        yield
    finally:
        Parallel.__call__, Parallel.print_progress = orig_call, orig_progress


class StageProgress:
    """Progress of a run of stages, each with folds: rich bars in a terminal, else log lines.

    Parameters
    ----------
    console : rich.console.Console
        Where progress goes (:func:`progress_console`: standard error).
    n_stages : int
        Number of stages.
    plain : bool, optional
        Force plain timestamped lines (default: when ``console`` is not a terminal).
    interval_s : float
        Minimum seconds between two plain fold lines (the first and last fold of a stage are
        always printed); a stage without fold lines gets an "elapsed" line this often.

    Examples
    --------
    >>> from rich.console import Console
    >>> import io
    >>> buf = io.StringIO()
    >>> with StageProgress(Console(file=buf), 1, plain=True) as p, p.stage("Fig. 3a"):
    ...     p.fold(1, 2); p.fold(2, 2)
    >>> "fold 2/2" in buf.getvalue()
    True
    """

    def __init__(self, console, n_stages: int, *, plain: bool | None = None,
                 interval_s: float = LOG_INTERVAL_S) -> None:
        self.console = console
        self.n_stages = int(n_stages)
        self.plain = (not console.is_terminal) if plain is None else bool(plain)
        self.interval_s = float(interval_s)
        self._bar = None
        self._lock = threading.Lock()
        self._index = 0
        self._label = ""
        self._t0 = self._last = 0.0
        self._done = 0

    def __enter__(self) -> StageProgress:
        if not self.plain:
            self._bar = Progress(TextColumn("{task.description}"), BarColumn(),
                                 MofNCompleteColumn(), TextColumn("{task.fields[unit]}"),
                                 TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                                 console=self.console)
            self._bar.__enter__()
            self._all = self._bar.add_task("all stages", total=self.n_stages, unit="stages")
            self._folds = None
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
            self._bar = None

    def _line(self, text: str) -> None:
        self.console.print(f"{_stamp()}  {text}", soft_wrap=True, markup=False,
                           highlight=False)

    @contextlib.contextmanager
    def stage(self, label: str) -> Iterator[None]:
        """Context of one stage; folds run by joblib inside it are counted."""
        self._index += 1
        self._label = f"[{self._index}/{self.n_stages}] {label}"
        self._t0 = self._last = time.monotonic()
        self._done = 0
        if self._bar is not None:
            if self._folds is not None:
                self._bar.remove_task(self._folds)
            self._folds = self._bar.add_task(self._label, total=None, unit="folds")
            self._bar.update(self._all, description=f"stage {self._index}/{self.n_stages}")
        else:
            self._line(f"{self._label}: started")
        stop = threading.Event()
        beat = None
        if self._bar is None and self.interval_s > 0:
            # a stage whose folds do not go through joblib still shows it is alive
            beat = threading.Thread(target=self._heartbeat, args=(stop,), daemon=True)
            beat.start()
        ok = False
        try:
            with _count_folds(self.fold):
                yield
            ok = True
        finally:
            stop.set()
            if beat is not None:
                beat.join()
            took = time.monotonic() - self._t0
            if self._bar is not None:
                self._bar.advance(self._all)
            elif ok:
                self._line(f"{self._label}: done in {_clock(took)}")

    def _heartbeat(self, stop: threading.Event) -> None:
        while not stop.wait(self.interval_s / 2):
            with self._lock:
                now = time.monotonic()
                if now - self._last >= self.interval_s:
                    self._last = now
                    self._line(f"{self._label}: {_clock(now - self._t0)} elapsed")

    def fold(self, done: int, total: int) -> None:
        """Record that ``done`` of ``total`` folds of the current stage are complete."""
        with self._lock:
            if self._bar is not None and self._folds is not None:
                self._bar.update(self._folds, completed=done, total=max(total, 1))
                return
            if self._bar is not None or done == 0 or done == self._done:
                return
            self._done = done
            now = time.monotonic()
            if done < total and done > 1 and now - self._last < self.interval_s:
                return
            self._last = now
            elapsed = now - self._t0
            left = elapsed / done * (total - done)
            self._line(f"{self._label}: fold {done}/{total}, {_clock(elapsed)} elapsed"
                       + (f", about {_clock(left)} left" if done < total else ""))


@contextlib.contextmanager
def activity(console, label: str, *, heartbeat_s: float = 15.0) -> Iterator[None]:
    """Show that a long call without its own progress (``fit``) is running.

    In a terminal: a spinner with the elapsed time. Otherwise: a timestamped line at the start,
    one every ``heartbeat_s`` seconds and one at the end with the duration.
    """
    t0 = time.monotonic()
    if console.is_terminal:
        with Progress(SpinnerColumn(), TextColumn(label), TimeElapsedColumn(),
                      console=console, transient=True) as bar:
            bar.add_task(label, total=None)
            yield
        console.print(f"{label}: done in {_clock(time.monotonic() - t0)}", markup=False)
        return
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(heartbeat_s):
            console.print(f"{_stamp()}  {label}: {_clock(time.monotonic() - t0)} elapsed",
                          markup=False, soft_wrap=True)

    console.print(f"{_stamp()}  {label}: started", markup=False, soft_wrap=True)
    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
    console.print(f"{_stamp()}  {label}: done in {_clock(time.monotonic() - t0)}",
                  markup=False, soft_wrap=True)


@contextlib.contextmanager
def step_progress(console, label: str, *, interval_s: float = 0.0
                  ) -> Iterator[Callable[[str, int, int], None]]:
    """A ``progress(stage, done, total)`` callback for a call that reports its steps (``fit``).

    In a terminal: a bar with the current step and an estimate of the time left. Otherwise: a
    timestamped line per step with the elapsed time and the estimate, at most one every
    ``interval_s`` seconds (the first and the last step are always printed).
    """
    t0 = time.monotonic()
    if console.is_terminal:
        with Progress(TextColumn(label + ": {task.description}"), BarColumn(),
                      MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("left"),
                      TimeRemainingColumn(), console=console, transient=True) as bar:
            task = bar.add_task("starting", total=None)

            def update(stage: str, done: int, total: int) -> None:
                bar.update(task, description=stage, completed=done, total=total)

            yield update
        console.print(f"{label}: done in {_clock(time.monotonic() - t0)}", markup=False)
        return

    last = {"t": -float("inf"), "done": -1}

    def log(stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if done == last["done"] or (1 < done < total and now - last["t"] < interval_s):
            return
        last["t"], last["done"] = now, done
        elapsed = now - t0
        left = elapsed / done * (total - done) if done else 0.0
        console.print(f"{_stamp()}  {label}: {stage} ({done}/{total}), {_clock(elapsed)} "
                      f"elapsed" + (f", about {_clock(left)} left" if done < total else ""),
                      markup=False, soft_wrap=True)

    console.print(f"{_stamp()}  {label}: started", markup=False, soft_wrap=True)
    yield log
    console.print(f"{_stamp()}  {label}: done in {_clock(time.monotonic() - t0)}",
                  markup=False, soft_wrap=True)
