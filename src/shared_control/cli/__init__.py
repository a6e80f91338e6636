"""The ``shared-control`` command.

Sub-commands: ``demo`` (the main job on the synthetic twin), ``evaluate`` (the same evaluations on
a user's own recordings), ``generate`` (write the synthetic twin to disk), ``fit`` (fit and save a
controller), ``adapt`` (recalibrate a saved controller on a new session), ``run --replay``
(stream a stored trial through a saved controller), ``sim`` (play a trial in the simulated hand
and record a video), ``info`` (what a dataset file or a saved controller holds).

Exit codes: 0 success, 2 bad usage, bad input or an environment problem such as a full disk
(one line naming the file, field or option), 1 internal error (a bug: the traceback is printed
with ``--debug``, which is accepted anywhere on the line). Every output path is checked before
the work starts, and an existing output is replaced only with ``--force``.

One module per sub-command, named after it (``cli.demo``, ``cli.fit``, ...), holds its options,
``add_parser(sub, common) -> ArgumentParser`` (``sub``: the sub-parsers of the
``shared-control`` parser; ``common``: the parent parser of the options accepted anywhere on
the line), and its work, ``cmd_<name>(args) -> int`` (the exit code); the helpers several of
them use are in ``cli._common``. This module wires them into one parser and maps errors to
exit codes.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback
from collections.abc import Callable, Sequence

from shared_control import __version__
from shared_control.cli import adapt, demo, evaluate, fit, generate, info, live, run, sim, stream
from shared_control.cli import export as export_cmd
from shared_control.cli._common import EXIT_BAD_INPUT, EXIT_INTERNAL, Help, UsageError
from shared_control.errors import SharedControlError

__all__ = ["main"]

#: The sub-command modules, in the order of ``shared-control --help``.
_MODULES = (demo, evaluate, generate, fit, adapt, run, sim, stream, live, info, export_cmd)

_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "demo": demo.cmd_demo, "evaluate": evaluate.cmd_evaluate, "generate": generate.cmd_generate,
    "fit": fit.cmd_fit, "adapt": adapt.cmd_adapt, "run": run.cmd_run, "sim": sim.cmd_sim,
    "info": info.cmd_info, "export": export_cmd.cmd_export, "stream": stream.cmd_stream,
    "live": live.cmd_live}

#: OSError numbers that come from the environment (disk, permissions, limits), not from a bug.
_ENVIRONMENT_ERRNOS = frozenset(getattr(errno, n) for n in (
    "ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "EIO", "EMFILE", "ENFILE", "ENAMETOOLONG",
    "ENOTDIR", "EISDIR", "EEXIST", "ENOENT", "EXDEV", "EFBIG", "ELOOP", "EBUSY", "ETXTBSY",
) if hasattr(errno, n))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``shared-control`` command.

    Returns
    -------
    argparse.ArgumentParser
        The parser with every sub-command; ``--debug`` is accepted before or after the
        sub-command.
    """
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="print the traceback of an internal error")
    ap = argparse.ArgumentParser(
        prog="shared-control", formatter_class=Help, parents=[common],
        description="Shared control of an assistive prosthetic hand (EMG + accelerometer -> "
        "intent -> HDC recall of reactive actuation).",
        epilog="example:\n  shared-control demo --out demo-out\n\nexit codes: 0 success, 2 bad "
        "usage, input or environment (one line naming it), 1 internal error")
    ap.add_argument("--version", action="version", version=f"shared-control {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in _MODULES:
        module.add_parser(sub, common)
    return ap


def _one_line(exc: BaseException) -> str:
    # one line: a profile with several problems lists them separated by "; "
    first, *rest = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()] or [""]
    return first + (" " + "; ".join(rest) if rest else "")


def _os_message(exc: OSError) -> str:
    where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f)
    what = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        what = "no space left on device (free some space or choose another output)"
    return f"{where}: {what}" if where else what


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 success, 2 bad usage, input or environment (one line on standard
        error naming the file, field or option), 1 internal error, 130 interrupted. Bad usage
        found by the parser exits through :class:`SystemExit` with code 2.
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    name = f"shared-control {args.command}"
    try:
        return _COMMANDS[args.command](args)
    except (SharedControlError, UsageError) as exc:
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print(f"{name}: error: out of memory; try a smaller --dim, --n-kernels or --n-jobs",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if isinstance(exc, OSError) and exc.errno in _ENVIRONMENT_ERRNOS:
            # the disk, the permissions or a limit of the machine, not a bug
            if debug:
                traceback.print_exc()
            print(f"{name}: error: {_os_message(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        # a bug: say so, keep the traceback behind --debug
        if debug:
            traceback.print_exc()
        print(f"{name}: internal error: {type(exc).__name__}: {exc}"
              " (rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
