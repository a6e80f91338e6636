"""The fitted controller in a device: a self-contained C99 library of its session.

:func:`export_controller` writes the library of a fitted
:class:`~shared_control.control.SharedController` (constant tables + ``sc_step`` /
``sc_reset``: ``ControllerSession.step`` in C, trackers, sensor checks, rest watch and
actuation policy included); :class:`HostLibrary` compiles it with the system C compiler and
calls it from Python, which is how the tests check it against the Python session;
:func:`cross_build` and :func:`run_qemu` build it for a Cortex-M4 and run it on QEMU's
``mps2-an386``. See ``docs/device.md``.
"""

from shared_control.device._cross import (
    CrossBuild,
    QemuRun,
    cross_build,
    cross_tools,
    parse_run,
    run_qemu,
    write_vectors,
)
from shared_control.device._export import (
    DEVICE_BUDGET,
    DEVICE_CHANNEL_STEP,
    DEVICE_PARAMS,
    PRESETS,
    ExportReport,
    export_controller,
)
from shared_control.device._host import HostLibrary, build_host
from shared_control.device._tables import words32

__all__ = ["DEVICE_BUDGET", "DEVICE_CHANNEL_STEP", "DEVICE_PARAMS", "PRESETS", "CrossBuild",
           "ExportReport", "HostLibrary", "QemuRun", "build_host", "cross_build", "cross_tools",
           "export_controller", "parse_run", "run_qemu", "words32", "write_vectors"]
