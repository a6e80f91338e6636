"""``shared-control live``: LSL sensor streams -> a saved controller -> the hand, recorded."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

import numpy as np

from shared_control.cli._common import (
    UsageError,
    check_output_file,
    command_parser,
    existing_dir,
    int_in,
    warn,
)

__all__ = ["add_parser", "cmd_live"]


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not 0.0 < v <= 86_400.0:
        raise argparse.ArgumentTypeError(f"must be above 0 and at most 86400 s, got {v:g}")
    return v


def _hand(text: str) -> str:
    if text in ("none", "sim") or (text.startswith("rob0142:") and len(text) > 8):
        return text
    raise argparse.ArgumentTypeError(f"expected none, sim or rob0142:PORT, got {text!r}")


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``live`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "live", "run a saved controller on live LSL sensor streams and "
                       "drive the hand, recording the session",
                       "shared-control live --model model --emg scEMG --acc scACC --hand sim "
                       "--record session.h5", common)
    p.add_argument("--model", type=existing_dir, required=True, help="saved controller folder")
    p.add_argument("--emg", metavar="NAME", help="LSL stream (name or type) of the EMG: raw at "
                   "a multiple of the frame rate, or MAV frames at the frame rate")
    p.add_argument("--acc", metavar="NAME", help="LSL stream (name or type) of the "
                   "accelerometer (3 axes, g or m/s^2)")
    p.add_argument("--force", metavar="NAME", default=None,
                   help="LSL stream of fingertip pressure (one channel per sensed digit, N) or "
                   "of force-state indices (type ForceState); without it the force state comes "
                   "from --hand sim, else it is no_contact")
    p.add_argument("--truth", metavar="NAME", default=None,
                   help="LSL text stream of the frames' labels (stream publishes PREFIXTruth), "
                   "shown in the view and printed beside the decisions")
    p.add_argument("--markers", metavar="NAME", default=None,
                   help="LSL text stream of labels (\"SUBTASK\" or \"ADL SUBTASK\", each until "
                   "the next) that label the recorded frames, so fit and adapt take the "
                   "recording; shown as the truth when --truth is not given")
    p.add_argument("--hand", type=_hand, default="none",
                   help="rob0142:PORT (the ROB0142 on a serial port), sim (the MuJoCo hand) or "
                   "none (decisions printed)")
    p.add_argument("--record", type=Path, default=None, metavar="FILE.h5",
                   help="record the session: FILE.h5 (dataset format: the frames) and "
                   "FILE.live.h5 (streams with LSL timestamps, frames, decisions, events)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace existing recording files (refused otherwise)")
    p.add_argument("--view", action="store_true",
                   help="show the session in the rerun viewer (pip install shared-control[view])")
    p.add_argument("--view-save", type=Path, default=None, metavar="FILE.rrd",
                   help="with --view: write the view to FILE.rrd instead of opening a viewer")
    p.add_argument("--force-calibration", type=Path, default=None, metavar="FILE.json",
                   help="force-state thresholds of a pressure stream (default: MODEL.force.json "
                   "beside the model folder)")
    p.add_argument("--calibrate-force", action="store_true",
                   help="calibrate the force-state estimator on --force (rest, then a firm "
                   "grip), save it to --force-calibration and exit")
    p.add_argument("--calibrate-s", type=_seconds, default=3.0,
                   help="seconds of each calibration phase")
    p.add_argument("--sim-adl", default=None, help="with --hand sim: the ADL whose object is on "
                   "the table (default: the model's first ADL)")
    p.add_argument("--subject", default="live", help="subject name of the recorded trial")
    p.add_argument("--adl", default=None, help="the ADL the recorded session is of (default: "
                   "the model's first ADL); its sub-task labels are the controller's decisions "
                   "unless --markers gives them")
    p.add_argument("--wait-s", type=_seconds, default=10.0,
                   help="seconds to wait for each stream to appear")
    p.add_argument("--max-lag-s", type=_seconds, default=0.25,
                   help="seconds the accelerometer or force stream may lag behind the EMG "
                   "before a frame goes on without it")
    p.add_argument("--stall-s", type=_seconds, default=None,
                   help="seconds without a frame before the hand gets the safe actuation "
                   "(default: the model's max_held_frames frame periods)")
    p.add_argument("--idle-exit-s", type=_seconds, default=None,
                   help="end the session when no sample arrived for this long (default: run "
                   "until Ctrl-C or SIGTERM)")
    p.add_argument("--max-frames", type=int_in("every"), default=None,
                   help="end the session after N frames")
    p.add_argument("--every", type=int_in("every"), default=1,
                   help="with --hand none: print every N-th decision")
    return p


def _calibrate(args: argparse.Namespace, ctl: object, path: Path) -> int:
    from shared_control.live import ForceStateEstimator, open_stream

    rate = float(ctl.frame_rate_hz_)  # type: ignore[attr-defined]
    stream = open_stream("force", "--force", args.force, wait_s=args.wait_s, n_channels=None,
                         frame_rate_hz=rate)
    if stream.force_role != "pressure":
        raise UsageError(f"--force {args.force}: a force-state stream needs no calibration")

    def collect(prompt: str) -> np.ndarray:
        stream.pull()  # what arrived before the prompt belongs to no phase
        print(prompt, file=sys.stderr, flush=True)
        rows, times = [], []
        end = time.monotonic() + args.calibrate_s
        while time.monotonic() < end:
            x, t = stream.pull()
            rows.append(x)
            times.append(t)
            time.sleep(0.005)
        x, t = np.vstack(rows), np.concatenate(times)
        if len(t) == 0:
            raise UsageError(f"--force {args.force}: no pressure samples arrived")
        k = np.floor((t - t[0]) * rate).astype(np.int64)
        return np.array([x[k == i].mean(axis=0) for i in np.unique(k)])

    rest = collect(f"calibrating: keep the fingertips free of any contact ({args.calibrate_s:g} s)")
    grip = collect(f"now close the hand firmly on an object and hold ({args.calibrate_s:g} s)")
    stream.close()
    try:
        est = ForceStateEstimator.calibrate(rest, grip, frame_rate_hz=rate)
    except ValueError as exc:
        raise UsageError(f"calibration failed: {exc}") from None
    est.save(path)
    print(f"saved {path}: touch from {est.touch_n:.3g} N, gripping from {est.grip_n:.3g} N, "
          f"slipping at a fall faster than {est.slip_rate_n_s:.3g} N/s")
    return 0


def cmd_live(args: argparse.Namespace) -> int:
    """``shared-control live``: run a live session. Returns the exit code."""
    try:
        import pylsl  # noqa: F401
    except ImportError as exc:
        raise UsageError(f"pylsl is not installed ({exc}); pip install pylsl") from None
    from shared_control.control import SharedController
    from shared_control.live import (
        ForceStateEstimator,
        LiveOptions,
        LiveRunner,
        Recorder,
        default_path,
        make_hand,
        open_markers,
        open_stream,
        sidecar_path,
    )

    calibration = args.force_calibration or default_path(args.model)
    if args.calibrate_force and not args.force:
        raise UsageError("--calibrate-force needs --force NAME (the pressure stream)")
    if not args.calibrate_force and (not args.emg or not args.acc):
        raise UsageError("--emg NAME and --acc NAME are required")
    if args.markers and args.truth and args.markers != args.truth:
        raise UsageError(f"--markers {args.markers} and --truth {args.truth} name different "
                         "streams: the marker stream is shown as the truth; give one")
    if args.markers and args.record is None:
        raise UsageError("--markers labels a recording: give --record FILE.h5")
    if args.record is not None:
        for p in (args.record, sidecar_path(args.record)):
            if p.is_file() and not p.is_symlink() and not args.overwrite:
                raise UsageError(f"{p}: exists; pass --overwrite to replace it")
            check_output_file(p, force=True, what="recording")
    view = None
    if args.view:
        from shared_control.live import LiveView, check_rerun

        check_rerun()
    ctl = SharedController.load(args.model)
    if args.calibrate_force:
        return _calibrate(args, ctl, calibration)
    adls = tuple(getattr(ctl, "adls_", ()))
    for opt, value in (("--adl", args.adl), ("--sim-adl", args.sim_adl)):
        if value is not None and value not in adls:
            raise UsageError(f"{opt} {value!r} is not an ADL of the model (known: "
                             f"{', '.join(adls)})")
    sim_adl = args.sim_adl or adls[0]
    rec_adl = args.adl or adls[0]
    rate = float(ctl.frame_rate_hz_)
    # every stream is checked before the hand moves
    streams = {"emg": open_stream("emg", "--emg", args.emg, wait_s=args.wait_s,
                                  n_channels=int(ctl.n_emg_channels_), frame_rate_hz=rate),
               "acc": open_stream("acc", "--acc", args.acc, wait_s=args.wait_s, n_channels=3,
                                  frame_rate_hz=rate)}
    # (the force inlet opens last: `stream` waits for it before the first frame goes out)
    truth = None
    if args.markers or args.truth:
        opt = "--markers" if args.markers else "--truth"
        truth = open_markers(opt, args.markers or args.truth, wait_s=args.wait_s)
    estimator = None
    if args.force:
        streams["force"] = open_stream("force", "--force", args.force, wait_s=args.wait_s,
                                       n_channels=None, frame_rate_hz=rate)
        if streams["force"].force_role == "pressure":
            if not calibration.is_file():
                raise UsageError(f"--force {args.force} is a pressure stream but there is no "
                                 f"calibration at {calibration}: run `shared-control live "
                                 f"--model {args.model} --force {args.force} --calibrate-force` "
                                 f"first")
            estimator = ForceStateEstimator.load(calibration)
    for s in streams.values():
        d = s.description
        print(f"{s.option} {d.name} ({d.type}): {d.n_channels} channels at {d.rate_hz:g} Hz"
              + (f", {d.unit}" if d.unit else "") + (f", {d.content}" if d.content else ""),
              file=sys.stderr)
    if args.hand != "sim" and not args.force:
        warn("no --force stream and no simulated hand: the force state is no_contact")
    recorder = None
    meta = {"model": str(args.model), "hand": args.hand, "frame_rate_hz": rate,
            "streams": {r: s.description.__dict__ for r, s in streams.items()},
            "started_unix_s": time.time()}
    runner_box: dict[str, LiveRunner] = {}

    def hand_error(msg: str) -> None:
        if "runner" in runner_box:
            runner_box["runner"].on_hand_error(msg)

    hand = make_hand(args.hand, ctl.profile, 1.0 / rate, sim_adl, on_error=hand_error,
                     every=args.every)
    try:
        if args.record is not None:
            recorder = Recorder(args.record, int(ctl.n_emg_channels_), rate,
                                {r: (s.description.n_channels, s.description.__dict__)
                                 for r, s in streams.items()}, meta, adl=rec_adl,
                                subtasks=ctl.profile.subtasks(rec_adl), subject=args.subject,
                                overwrite=args.overwrite,
                                labels="markers" if args.markers else "controller")
        if args.view:
            view = LiveView(ctl, save=args.view_save, hand=hand)
    except BaseException:
        hand.close()
        raise
    options = LiveOptions(max_lag_s=args.max_lag_s, stall_s=args.stall_s,
                          idle_exit_s=args.idle_exit_s, max_frames=args.max_frames)
    runner = LiveRunner(ctl, streams, hand, recorder=recorder, view=view, options=options,
                        force_estimator=estimator, truth=truth)
    runner_box["runner"] = runner
    stop = {"now": False}

    def _stop(sig: int, _frm: object) -> None:
        stop["now"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGTERM, signal.SIGINT)}
    print(f"live: {args.hand} hand, {rate:g} Hz frames; Ctrl-C or SIGTERM ends the session",
          file=sys.stderr, flush=True)
    try:
        summary = runner.run(lambda: stop["now"])
    finally:
        runner.close()
        for s, h in old.items():
            signal.signal(s, h)
    lat = summary.decide_ms
    p50, p99 = (np.percentile(lat, [50, 99]) if lat.size else (float("nan"),) * 2)
    print(f"{summary.n_frames} frames, {summary.n_safe} safe decisions, {summary.stalls} stalls, "
          f"{summary.clock_jumps} clock jumps, {summary.hand_errors} hand errors; last sample "
          f"-> decision p50 {p50:.2f} ms, p99 {p99:.2f} ms"
          + (f"; recorded to {args.record} and {sidecar_path(args.record)}"
             if args.record else ""), file=sys.stderr, flush=True)
    return 0
