"""``shared-control stream``: publish a stored trial as LSL outlets (to try ``live``)."""

from __future__ import annotations

import argparse
import signal
import sys
import time

from shared_control.cli._common import (
    UsageError,
    command_parser,
    existing_file,
    int_in,
)

__all__ = ["add_parser", "cmd_stream"]


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not 0.0 <= v <= 86_400.0:
        raise argparse.ArgumentTypeError(f"must be from 0 to 86400 s, got {v:g}")
    return v


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``stream`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "stream", "publish a stored trial as LSL outlets (EMG, "
                       "accelerometer, force state, fingertip pressure) for trying live",
                       "shared-control stream --replay twin.h5 --trial 2 --realtime", common)
    p.add_argument("--replay", type=existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--trial", type=int_in("trial"), default=0,
                   help="index of the trial in the file (see shared-control info FILE)")
    p.add_argument("--realtime", action="store_true",
                   help="pace the frames at the recording's frame rate (else as fast as they can "
                   "be pushed, up to 6 minutes of them; the timestamps are the same)")
    p.add_argument("--emg", choices=("raw", "mav"), default="raw",
                   help="publish the raw signals at the trial's raw rate when it has them, or "
                   "the 50 ms MAV frames at the frame rate")
    p.add_argument("--prefix", default="sc",
                   help="prefix of the outlet names (PREFIXEMG, PREFIXACC, PREFIXForceState, "
                   "PREFIXPressure)")
    p.add_argument("--max-frames", type=int_in("every"), default=None,
                   help="publish only the first N frames")
    p.add_argument("--wait-s", type=_seconds, default=60.0,
                   help="seconds to wait for a consumer of the EMG and ACC outlets before "
                   "publishing")
    p.add_argument("--linger-s", type=_seconds, default=30.0,
                   help="after the last frame, keep the outlets open until the consumer "
                   "disconnects or this many seconds passed (a consumer slower than the "
                   "publisher is still reading)")
    p.add_argument("--loop", action="store_true", help="start the trial again at its end "
                   "(with continuing timestamps) until stopped")
    return p


def cmd_stream(args: argparse.Namespace) -> int:
    """``shared-control stream``: publish a stored trial. Returns the exit code."""
    from shared_control.data import Dataset

    try:
        import pylsl

        from shared_control.live import TrialPublisher
    except ImportError as exc:
        raise UsageError(f"pylsl is not installed ({exc}); pip install pylsl") from None
    dataset = Dataset.load(args.replay)
    if not 0 <= args.trial < len(dataset):
        raise UsageError(f"--trial {args.trial} out of range: {args.replay} has "
                         f"{len(dataset)} trials (indices 0 to {len(dataset) - 1})")
    trial = dataset.trials[args.trial]
    pub = TrialPublisher(trial, prefix=args.prefix, raw=args.emg == "raw")
    what = (f"raw EMG at {pub.rate_hz:g} Hz" if pub.raw
            else f"MAV frames at {trial.frame_rate_hz:g} Hz")
    if args.emg == "raw" and not pub.raw:
        print(f"warning: trial {trial.id} has no raw signals: publishing its MAV frames",
              file=sys.stderr)
    print(f"publishing {trial.id} ({trial.n_frames} frames, {what}) as LSL streams "
          f"{args.prefix}EMG, {args.prefix}ACC, {args.prefix}ForceState, {args.prefix}Pressure",
          file=sys.stderr, flush=True)
    stopping = {"now": False}

    def _stop(_sig: int, _frm: object) -> None:
        stopping["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    if not pub.wait_for_consumers(args.wait_s):
        raise UsageError(f"no consumer connected to {args.prefix}EMG and {args.prefix}ACC "
                         f"within --wait-s {args.wait_s:g} s (start shared-control live)")
    # a consumer opens its inlets one after the other: give its force inlet (either outlet)
    # a moment, so that no frame goes out before it listens
    end = time.monotonic() + min(3.0, args.wait_s)
    while (time.monotonic() < end and not pub.force.have_consumers()
           and not pub.pressure.have_consumers()):
        time.sleep(0.02)
    time.sleep(0.2)
    import pylsl

    start = pylsl.local_clock() + 0.05
    n = 0
    while not stopping["now"]:
        k = pub.publish(realtime=args.realtime, max_frames=args.max_frames, start_s=start,
                        stop=lambda: stopping["now"])
        n += k
        start += k * pub.period_s
        if not args.loop:
            break
    print(f"published {n} frames", file=sys.stderr, flush=True)
    end = time.monotonic() + args.linger_s
    while (time.monotonic() < end and not stopping["now"]
           and (pub.emg.have_consumers() or pub.acc.have_consumers())):
        time.sleep(0.05)
    return 0
