"""The Fig. 4a experiment (shared_control.experiments.intent) on a small hand-made dataset."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from shared_control.experiments import intent

from ._corpus import comb_trial, jar_trial


class _TinyDataset:
    """Just what intent.run reads: trials (subject, trial), sequences(), indicators(), adls."""

    def __init__(self, n_subjects: int = 2, n_trials: int = 4, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.trials, self._seqs, self._inds = [], [], []
        for s in range(n_subjects):
            for adl, make, lo, hi in (
                ("open_jar", jar_trial, 2, 5),
                ("comb_hair", comb_trial, 2, 7),
            ):
                for t in range(n_trials):
                    seq, ind = make(int(rng.integers(lo, hi)))
                    self.trials.append(SimpleNamespace(subject=f"S{s + 1}", trial=t, adl=adl))
                    self._seqs.append((adl, seq))
                    self._inds.append(ind)
        self.adls = ("open_jar", "comb_hair")
        self.profile = None

    def sequences(self):
        return list(self._seqs)

    def indicators(self):
        return list(self._inds)


@pytest.fixture(scope="module")
def result():
    return intent.run(_TinyDataset(), alphas=(0.1, 1.0), errors=(0.1,))


def test_result_shape_and_values(result):
    json.dumps(result)  # plain data
    assert result["models"] == list(intent.MODELS)
    assert result["subjects"] == ["S1", "S2"]
    assert result["recurrent_adls"] == ["open_jar", "comb_hair"]
    assert result["paper"]["mean"] == 0.92
    for name in intent.MODELS:
        pm = result["per_model"][name]
        assert 0.0 <= pm["mean"] <= 1.0
        assert set(pm["per_adl"]) == {"open_jar", "comb_hair"}
        assert set(pm["per_adl"]["comb_hair"]["per_subject"]) == {"S1", "S2"}
    # Every held-out step counted once: jar trials have 2 n + 2 steps from t = 1.
    n_steps = result["n_steps"]
    assert sum(n_steps["open_jar"].values()) == sum(
        len(s) - 1 for a, s in _TinyDataset().sequences() if a == "open_jar"
    )
    assert len(result["alpha_sweep"]["dbn"]) == 2
    assert len(result["error_sweep"]["dbn_duration_noise_aware"]) == 1


def test_indicator_helps_on_the_recurrent_adls(result):
    pm = result["per_model"]
    # The true indicator pins every loop exit of these deterministic trials.
    assert pm["dbn"]["mean"] == 1.0
    assert pm["markov"]["mean"] < 0.95
    assert pm["most_frequent"]["mean"] < pm["markov"]["mean"]
    assert result["indicator_gain"]["comb_hair"] > 0.05
    assert pm["dbn_noisy"]["mean"] < pm["dbn"]["mean"]


def test_plot_writes_png(result, tmp_path):
    path = tmp_path / "fig4a.png"
    intent.plot(json.loads(json.dumps(result)), path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_arguments():
    with pytest.raises(ValueError, match="indicator_error"):
        intent.run(_TinyDataset(n_subjects=1, n_trials=2), indicator_error=2.0)
