"""experiments.recognition on a tiny synthetic twin: structure, JSON, plots."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments import recognition as R


@pytest.fixture(scope="module")
def tiny():
    return generate(default_profile(), n_subjects=1, n_trials=3, seed=1,
                    adls=["open_jar", "drink_from_cup"])


def test_run_adl_structure_and_plot(tiny, tmp_path):
    res = R.run_adl(tiny, dim=1024)
    json.dumps(res)  # plain data
    assert res["n_folds"] == 3
    assert set(res["per_subject"]) == {"S1"}
    assert set(res["per_adl"]) == {"open_jar", "drink_from_cup"}
    assert 0.5 <= res["mean_accuracy"] <= 1.0  # two ADLs: far above chance
    assert res["paper"]["mean_accuracy"] == 0.925
    assert res["timing_s"]["total"] > 0
    R.plot_adl(res, tmp_path / "a.png")
    assert (tmp_path / "a.png").stat().st_size > 1000


def test_run_subtask_structure_and_plot(tiny, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = R.run_subtask(tiny, n_kernels=336)
    json.dumps(res)
    assert res["n_folds"] == 6  # (subject, ADL, held-out trial)
    assert res["mean_accuracy"] > 0.3
    assert res["paper"]["mean_accuracy"] == 0.917
    R.plot_subtask(res, tmp_path / "b.png")
    R.plot({"adl": R.run_adl(tiny, dim=512, indicator=False), "subtask": res},
           tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_channel_dropout_runs(tiny):
    res = R.run_channel_dropout(tiny, ks=(0, 30), dim=1024)
    assert res["ks"] == [0, 30] and len(res["mean_accuracy"]) == 2
    assert all(np.isfinite(res["mean_accuracy"]))
