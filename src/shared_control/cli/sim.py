"""``shared-control sim``: play a stored trial through a saved controller in the simulated
Shadow hand and record a video."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from shared_control import state
from shared_control.cli._common import (
    UsageError,
    add_force,
    check_output_file,
    command_parser,
    existing_dir,
    existing_file,
    int_in,
    model_and_trial,
    seen_in_training,
    warn,
)

__all__ = ["add_parser", "cmd_sim"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``sim`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "sim", "play a stored trial through a saved controller in the "
                       "simulated Shadow hand and record a video",
                       "shared-control sim --model model --replay twin.h5 --trial 2 "
                       "--video hand.mp4", common)
    p.add_argument("--model", type=existing_dir, required=True, help="saved controller folder")
    p.add_argument("--replay", type=existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--trial", type=int_in("trial"), default=0,
                   help="index of the trial in the file (see shared-control info FILE)")
    p.add_argument("--video", type=Path, required=True, help="output video (.mp4 or .gif)")
    add_force(p, "video file")
    p.add_argument("--max-frames", type=int_in("every"), default=None,
                   help="play only the first N frames of the trial (default: all)")
    return p


def cmd_sim(args: argparse.Namespace) -> int:
    """``shared-control sim``: play a trial in the simulated hand and write a video.
    Returns the exit code."""
    if args.video.suffix.lower() not in (".mp4", ".gif"):
        raise UsageError(f"--video {args.video}: expected a .mp4 or .gif file name")
    check_output_file(args.video, force=args.force, what="video file")
    args.video.parent.mkdir(parents=True, exist_ok=True)
    # Temporaries of killed runs (their process is gone): the encoder of such a run stops at
    # the end of its input pipe, but its partial video stays behind until removed here.
    tmp_kind = "tmp" + args.video.suffix
    state.clean_stale(args.video.parent, args.video.name, (tmp_kind,))
    ctl, trial = model_and_trial(args)
    seen = seen_in_training(args.model, trial, args.replay)
    if seen:
        warn(seen)
    try:
        from shared_control.sim import simulate_trial
    except ImportError as exc:
        raise UsageError(f"the simulator cannot be loaded ({exc}); install the project with "
                         "its pinned dependencies (make install)") from None
    from shared_control.experiments import pipeline

    n = trial.n_frames if args.max_frames is None else min(args.max_frames, trial.n_frames)
    console = pipeline.progress_console()
    with pipeline.step_progress(console, f"simulating {trial.id}", interval_s=10.0) as progress:
        def on_frame(i, env, decision, truth) -> None:
            progress("frames", min(i + 1, n), n)

        # filmed into a hidden sibling and renamed when complete: an interrupted run never
        # leaves a truncated video under the requested name
        tmp = args.video.parent / state.temp_name(args.video.name, tmp_kind)
        try:
            try:
                result = simulate_trial(ctl, trial, ctl.profile, video=tmp, on_frame=on_frame,
                                        max_frames=args.max_frames)
            except RuntimeError as exc:
                if "GL" not in str(exc) and "imageio" not in str(exc):
                    raise
                raise UsageError(f"{args.video}: {exc}") from None  # the machine, not a bug
            if args.video.is_symlink():
                raise UsageError(f"{args.video}: is a symbolic link; refusing to write through it")
            os.replace(tmp, args.video)
        finally:
            if tmp.exists():
                tmp.unlink()
    held = getattr(result, "success", None)
    print(f"wrote {args.video}: {trial.id} played in the simulated hand"
          + ("" if held is None else f"; object {'lifted and held' if held else 'not held'}"))
    return 0
