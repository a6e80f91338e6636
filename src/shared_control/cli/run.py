"""``shared-control run``: stream a stored trial through a saved controller."""

from __future__ import annotations

import argparse
import sys
from collections import Counter

from shared_control.cli._common import (
    command_parser,
    existing_dir,
    existing_file,
    int_in,
    model_and_trial,
    seen_in_training,
    warn,
)

__all__ = ["add_parser", "cmd_run"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``run`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "run", "stream a stored trial through a saved controller",
                       "shared-control run --model model --replay twin.h5 --trial 2 --every 20",
                       common)
    p.add_argument("--model", type=existing_dir, required=True, help="saved controller folder")
    p.add_argument("--replay", type=existing_file, required=True, help="dataset file (.h5)")
    p.add_argument("--trial", type=int_in("trial"), default=0,
                   help="index of the trial in the file (see shared-control info FILE)")
    p.add_argument("--realtime", action="store_true",
                   help="pace frames at the recording's frame rate instead of as fast as possible")
    p.add_argument("--every", type=int_in("every"), default=1,
                   help="print every N-th decision (a progress bar is shown when N > 1)")
    return p


def _truth(profile, trial, i: int) -> tuple[str, str | None]:
    sub = str(trial.subtask[i])
    try:
        return sub, profile.actuation(trial.adl, sub, str(trial.force_state[i]))
    except Exception:  # a label the profile cannot map: no true actuation
        return sub, None


def _line(i: int, t: float, d, true_sub: str, true_act: str | None) -> str:
    line = (f"{i:6d} {t:7.2f}s adl={d.adl}({d.adl_confidence:.2f}) "
            f"last={d.last_subtask}({d.subtask_confidence:.2f}) "
            f"now={d.subtask}({d.intent_confidence:.2f}) "
            f"act={d.actuation}({d.recall_confidence:.2f})")
    mark = "" if true_act is None else (" ok" if d.actuation == true_act else " WRONG")
    line += f" | true now={true_sub} act={true_act or '-'}{mark}"
    if d.safe:
        line += f" SAFE({d.reason})"
    return line


def cmd_run(args: argparse.Namespace) -> int:
    """``shared-control run``: stream a stored trial through a saved controller.
    Returns the exit code."""
    from tqdm import tqdm

    from shared_control.control import replay

    ctl, trial = model_and_trial(args)
    if trial.adl not in getattr(ctl, "subtasks_", {trial.adl: ()}):
        warn(f"the model was not fitted on ADL {trial.adl!r}; it cannot recognise it")
    seen = seen_in_training(args.model, trial, args.replay)
    if seen:
        warn(seen)
    warm = int(getattr(ctl, "warmup_frames", 0) or 0)
    if trial.n_frames <= warm:
        warn(f"trial {trial.id} has {trial.n_frames} frames, no more than the model's "
             f"{warm}-frame warm-up: every decision will be the safe actuation")
    print(f"replaying {trial.id}: {trial.n_frames} frames at {trial.frame_rate_hz:g} Hz "
          f"(per-layer confidences in parentheses; truth from the file)")
    reasons: Counter[str] = Counter()
    n_safe = hits = sub_hits = n_true = 0
    period = 1.0 / float(trial.frame_rate_hz)
    bar = tqdm(total=trial.n_frames, unit="frame", file=sys.stderr,
               disable=args.every == 1 or not sys.stderr.isatty())
    for i, d in enumerate(replay(ctl, trial, realtime=args.realtime)):
        bar.update(1)
        true_sub, true_act = _truth(ctl.profile, trial, i)
        if d.safe:
            n_safe += 1
            reasons.update(d.reasons)
        if i >= warm and true_act is not None:
            n_true += 1
            hits += d.actuation == true_act
            sub_hits += d.subtask == true_sub
        if i % args.every == 0:
            text = _line(i, i * period, d, true_sub, true_act)
            tqdm.write(text) if args.every > 1 else print(text)
    bar.close()
    print(f"{trial.n_frames} frames, {n_safe} fail-safe decisions"
          + (f" ({dict(reasons)})" if reasons else ""))
    if n_true:
        print(f"after the {warm}-frame warm-up: actuation equal to the true one on "
              f"{100 * hits / n_true:.1f}% of {n_true} frames, current sub-task on "
              f"{100 * sub_hits / n_true:.1f}%")
    return 0
