"""A saved model that loads must step: consistent edits of a fitted model's state are either
refused by ``SharedController.load`` (ModelFormatError naming the field) or step without
raising. ``benchmarks/model_fuzz.py`` runs every edit of the same kinds; this runs a sample."""

from __future__ import annotations

import copy
import json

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


def _leaves(meta, path=()):
    if isinstance(meta, dict):
        for k, v in meta.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(meta, list):
        for i, v in enumerate(meta):
            yield from _leaves(v, (*path, i))
    else:
        yield path, meta


def _variants(v) -> list:
    if isinstance(v, bool):
        return [not v, None, 0, "x"]
    if isinstance(v, int | float):
        return [v + 1, v - 1, v * 2, 0, -1, 1e300, "x", None]
    return ["x", None, 0, f"{v}x"]


def _edits(meta, arrays) -> list[tuple[str, tuple, object]]:
    """Every scalar field with each of its variants, every array with four shape edits."""
    out = [("meta", path, bad) for path, v in _leaves(meta) for bad in _variants(v)]
    out += [("array", (key,), how) for key in sorted(arrays)
            for how in ("drop", "grow", "flat", "transpose")]
    return out


def _reshaped(v: np.ndarray, how: str) -> np.ndarray:
    if how == "drop":
        return v[:-1] if v.ndim and len(v) > 1 else np.zeros((2, *v.shape[1:]), v.dtype)
    if how == "grow":
        return np.concatenate([v, v[:1]]) if v.ndim and len(v) else np.zeros(2, v.dtype)
    if how == "flat":
        return v.reshape(-1)
    return v.T.copy() if v.ndim >= 2 else v.reshape(-1, 1)


def _apply(meta, arrays, edit):
    kind, path, how = edit
    if kind == "array":
        a = dict(arrays)
        a[path[0]] = _reshaped(np.asarray(a[path[0]]), how)
        return meta, a
    m = copy.deepcopy(meta)
    node = m
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = how
    return m, arrays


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
    meta, arrays = _apply(*saved, ("meta", path, value))
    state.save_state(tmp_path / "m", meta, arrays, kind="SharedController")
    with pytest.raises(ModelFormatError, match=field):
        SharedController.load(tmp_path / "m")


def test_a_longer_controller_window_than_the_layers_loads_and_steps(tmp_path, saved, trial):
    # The windows hold the layers' 100 frames: a consistent, if unusual, model.
    meta, arrays = _apply(*saved, ("meta", ("params", "window_frames"), 120))
    state.save_state(tmp_path / "m", meta, arrays, kind="SharedController")
    assert _load_and_step(tmp_path / "m", trial) == "stepped"


def test_whatever_loads_steps_over_random_edits(tmp_path, saved, trial, capsys):
    meta, arrays = saved
    edits = _edits(meta, arrays)
    rng = np.random.default_rng(0)
    picks = [edits[i] for i in rng.choice(len(edits), size=N_EDITS, replace=False)]
    picks += [("meta", p, v) for p, v, _ in KNOWN]
    counts = {"refused": 0, "stepped": 0, "unsavable": 0}
    for i, edit in enumerate(picks):
        m, a = _apply(meta, arrays, edit)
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
