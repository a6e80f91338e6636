"""The tiny controller exported and compiled once per session (skips without a C compiler)."""

from __future__ import annotations

import shutil

import pytest


@pytest.fixture(scope="session")
def tiny_export(tiny_controller, tmp_path_factory):
    from shared_control.device import export_controller

    out = tmp_path_factory.mktemp("device") / "export"
    report = export_controller(tiny_controller, out)
    return out, report


@pytest.fixture(scope="session")
def host_lib(tiny_export, tmp_path_factory):
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler (cc) on PATH")
    from shared_control.device import HostLibrary

    return HostLibrary(tiny_export[0], tmp_path_factory.mktemp("host"))


@pytest.fixture(scope="session")
def held_out(tiny_twin):
    """The held-out trial (trial 2) of each ADL of the tiny twin."""
    return tiny_twin.select(trials=[2]).trials
