"""A model saved by the code before the controller's redesign (commit a2f0904) still loads and
decides as it did then.

``data/model_a2f0904`` was fitted and saved by that commit's code (one user, open_jar and
drink_from_cup, trials 0-1, D = 1024, 168 kernels, ``acc_adl_kernels=168``, random_state 0,
with the options it had then: a boundary detector at weight 0, ``subtask_cv``, ...), and
``data/model_a2f0904_decisions.json.gz`` holds its decisions on trial 2 of open_jar. Fields
added since then are compared at what that model gives: it has no rest level, so it never
rests.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from shared_control.control import SharedController, replay

DATA = Path(__file__).parent / "data"


@pytest.mark.slow
def test_a_model_saved_before_the_redesign_decides_as_it_did(tiny_twin):
    ctrl = SharedController.load(DATA / "model_a2f0904")
    trial = tiny_twin.select(trials=[2], adl="open_jar").trials[0]
    want = json.loads(gzip.decompress((DATA / "model_a2f0904_decisions.json.gz").read_bytes()))
    got = [d.to_dict() for d in replay(ctrl, trial)]
    assert not any(d.pop("resting") for d in got)
    assert len(got) == len(want) == trial.n_frames
    bad = [i for i, (a, b) in enumerate(zip(got, want, strict=True)) if a != b]
    assert not bad, f"{len(bad)} frames differ, first {bad[0]}: {got[bad[0]]} != {want[bad[0]]}"
