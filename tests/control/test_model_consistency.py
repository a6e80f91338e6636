"""A saved model that loads must step: consistent edits of a fitted model's state are either
refused by ``SharedController.load`` (ModelFormatError naming the field) or step without
raising. ``benchmarks/model_fuzz.py`` runs every edit of the same kinds; this runs a sample."""

from __future__ import annotations

import json

import model_edits
import numpy as np
import pytest

from shared_control import state
from shared_control.control import SharedController
from shared_control.errors import ModelFormatError

#: Frames stepped on each model that loads (past the 100-frame window: every layer runs).
N_STEPS = 150
#: Random edits of the sample (of about 11,000).
N_EDITS = 300


@pytest.fixture(scope="module")
def saved(tmp_path_factory, tiny_controller):
    d = tmp_path_factory.mktemp("fuzz") / "model"
    tiny_controller.save(d)
    meta, arrays = state.load_state(d, kind="SharedController")
    return json.loads(json.dumps(meta)), dict(arrays)


@pytest.fixture(scope="module")
def trial(tiny_twin):
    return tiny_twin.select(trials=[2], adl="open_jar").trials[0]


def _load_and_step(directory, trial) -> str:
    """``"refused"`` (ModelFormatError at load) or ``"stepped"``; anything else raises."""
    try:
        ctrl = SharedController.load(directory)
    except ModelFormatError:
        return "refused"
    session = ctrl.session()
    for f in range(N_STEPS):
        session.step(trial.emg[f], trial.acc[f], str(trial.force_state[f]), 0.05 * f)
    return "stepped"


#: Edits that loaded and then raised (in ``step`` or as a plain ValueError at load) before
#: the cross-checks of ``control/_consistency.py``; each must be refused naming the field.
KNOWN = [
    (("params", "window_frames"), 99, "params/window_frames"),
    (("layers", "recent0", "n_axes"), 3000, "recent0/n_axes"),
    (("layers", "subtask1", "n_axes"), 4, "subtask1/n_axes"),
    (("layers", "acc_adl", "n_axes"), 6, "acc_adl/n_axes"),
    (("layers", "subtask_window_frames"), 200, "subtask_window_frames"),
    (("layers", "adl", "params", "window_frames"), 101, "adl/params/window_frames"),
    (("layers", "recall", "subtasks", 0, "name"), "x", "recall/subtasks"),
    (("layers", "recall", "subtasks", 3, "actuation", 1), "hold", "recall/subtasks/3"),
    (("layers", "recall", "safe_actuation"), "relax", "recall/safe_actuation"),
]


@pytest.mark.parametrize(("path", "value", "field"), KNOWN,
                         ids=[f"{'/'.join(map(str, p))}={v}" for p, v, _ in KNOWN])
def test_inconsistent_parts_are_refused_naming_the_field(tmp_path, saved, path, value, field):
    meta, arrays = model_edits.apply(*saved, ("meta", path, value))
    state.save_state(tmp_path / "m", meta, arrays, kind="SharedController")
    with pytest.raises(ModelFormatError, match=field):
        SharedController.load(tmp_path / "m")


def test_a_longer_controller_window_than_the_layers_loads_and_steps(tmp_path, saved, trial):
    # The windows hold the layers' 100 frames: a consistent, if unusual, model.
    meta, arrays = model_edits.apply(*saved, ("meta", ("params", "window_frames"), 120))
    state.save_state(tmp_path / "m", meta, arrays, kind="SharedController")
    assert _load_and_step(tmp_path / "m", trial) == "stepped"


def test_whatever_loads_steps_over_random_edits(tmp_path, saved, trial, capsys):
    meta, arrays = saved
    edits = model_edits.edits(meta, arrays)
    rng = np.random.default_rng(0)
    picks = [edits[i] for i in rng.choice(len(edits), size=N_EDITS, replace=False)]
    picks += [("meta", p, v) for p, v, _ in KNOWN]
    counts = {"refused": 0, "stepped": 0, "unsavable": 0}
    for i, edit in enumerate(picks):
        m, a = model_edits.apply(meta, arrays, edit)
        d = tmp_path / f"e{i}"
        try:
            state.save_state(d, m, a, kind="SharedController")
        except (ValueError, TypeError):
            counts["unsavable"] += 1  # the container refuses to write it (NaN, 1e300 ints)
            continue
        try:
            counts[_load_and_step(d, trial)] += 1
        except Exception as exc:  # the point of the test: nothing else may escape
            pytest.fail(f"edit {edit} loaded and then raised {type(exc).__name__}: {exc}")
    with capsys.disabled():
        print(f"\n{len(picks)} edits: {counts['refused']} refused at load, "
              f"{counts['stepped']} loaded and stepped {N_STEPS} frames, "
              f"{counts['unsavable']} not savable, 0 raised")
    assert counts["refused"] > 0 and counts["stepped"] > 0
