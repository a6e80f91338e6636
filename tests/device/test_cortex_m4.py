"""The Cortex-M4 build runs the same decisions on QEMU's mps2-an386 as the host build.

Skips when ``arm-none-eabi-gcc`` or ``qemu-system-arm`` is missing (``.ci/run`` installs them).
"""

from __future__ import annotations

import numpy as np
import pytest

from shared_control import device
from shared_control.data import FORCE_STATES

N_FRAMES = 130


@pytest.fixture(scope="session")
def vectors(held_out, tmp_path_factory):
    trial = held_out[0]
    force = np.array([FORCE_STATES.index(s) for s in trial.force_state[:N_FRAMES]])
    path = tmp_path_factory.mktemp("vectors") / "vectors.h"
    device.write_vectors(path, trial.emg[:N_FRAMES], trial.acc[:N_FRAMES], force)
    return path, trial.emg[:N_FRAMES], trial.acc[:N_FRAMES], force


@pytest.fixture(scope="session", params=["-Os", "-O2"])
def arm_run(request, tiny_export, vectors, tmp_path_factory):
    why = device.cross_tools()
    if why is not None:
        pytest.skip(f"Cortex-M4 tools: {why}")
    build = device.cross_build(tiny_export[0], vectors[0],
                               tmp_path_factory.mktemp("arm"), request.param)
    return build, device.parse_run(device.run_qemu(build.elf, timeout_s=120))


def test_device_decides_as_the_host(arm_run, host_lib, vectors):
    _, run = arm_run
    _, emg, acc, force = vectors
    host_lib.reset()
    want = []
    for t in range(N_FRAMES):
        r, d = host_lib.step(emg[t], acc[t], int(force[t]))
        want.append([r, d.adl, d.subtask, d.last_subtask, d.actuation, d.safe, d.reasons,
                     d.resting, d.recalled, d.work])
    assert run.decisions.shape == (N_FRAMES, 11)
    np.testing.assert_array_equal(run.decisions[:, :10], np.array(want))
    assert (run.decisions[-1, [1, 2, 4, 8]] >= 0).all()  # the last frames decided
    assert set(run.decisions[:, 9]) >= {1, 4}  # recognitions and classifications ran


def test_sizes_and_instruction_counts(arm_run, tiny_export):
    build, run = arm_run
    assert run.state_bytes == tiny_export[1].state_bytes
    assert run.insns_per_tick == pytest.approx(40.0, rel=0.01)  # 25 MHz SysTick, 1 ns/insn
    assert build.library_bss == 0  # the library keeps no static state
    assert build.flash_bytes >= tiny_export[1].table_bytes
    assert run.full_decision_insns > run.step_insns()[0] > 0
