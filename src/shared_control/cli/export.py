"""``shared-control export``: write the C99 library of a saved controller."""

from __future__ import annotations

import argparse
from pathlib import Path

from shared_control.cli._common import add_force, command_parser, existing_dir

__all__ = ["add_parser", "cmd_export"]


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser],
               common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``export`` sub-command to ``sub`` and return its parser (every command
    module has this, see :mod:`shared_control.cli`)."""
    p = command_parser(sub, "export",
                       "write a saved controller as a self-contained C99 library (docs/device.md)",
                       "shared-control export --model model --out model-c --preset device",
                       common)
    p.add_argument("--model", type=existing_dir, required=True, help="saved controller folder")
    p.add_argument("--out", type=Path, required=True, help="output folder of the C sources")
    p.add_argument("--preset", choices=("full", "device"), default="full",
                   help="device: refuse a model over 1 MB of tables or 192 KB of state")
    add_force(p, "export")
    return p


def cmd_export(args: argparse.Namespace) -> int:
    """``shared-control export``: returns the exit code."""
    from shared_control.control import SharedController
    from shared_control.device import export_controller

    ctl = SharedController.load(args.model)
    report = export_controller(ctl, args.out, preset=args.preset, force=args.force)
    print(report.summary())
    return 0
