"""experiments.closed_loop: run() on a tiny synthetic dataset, plot() to a PNG."""

import json

import pytest

from shared_control.data import default_profile
from shared_control.experiments import closed_loop


class _AlwaysHook:
    """A trivial controller: open for 1 s, then hook grip (the cup's grasp)."""

    def __init__(self):
        self.n = 0

    def reset(self):
        self.n = 0

    def step(self, emg, acc, force_state):
        self.n += 1

        class D:
            actuation = "open_hand" if self.n <= 20 else "hook_grip"
            adl = "drink_from_cup"
            subtask = None

        return D()


@pytest.fixture(scope="module")
def result():
    from shared_control.data import synthetic

    profile = default_profile()
    data = synthetic.generate(profile, n_subjects=1, n_trials=2, seed=0)
    cup = data.select(adl="drink_from_cup")
    return closed_loop.run(_AlwaysHook(), cup, profile, max_frames=160)


def test_run_returns_plain_data(result):
    json.dumps(result)  # JSON-serialisable
    assert result["n_episodes"] == 2
    assert [e["driver"] for e in result["episodes"]] == ["oracle", "controller"]
    row = result["per_adl"]["drink_from_cup"]
    assert row["object"] == "cup"
    assert row["oracle_actuation_agreement"] == [1.0]
    assert 0.0 <= row["controller_actuation_agreement"][0] < 1.0
    assert set(result["success_rate"]) == {"oracle", "controller"}
    assert "paper" in result and result["protocol"]["max_frames"] == 160
    assert all(len(e["trace"]) == 160 for e in result["episodes"])
    assert result["sim_speed"]["sim_s"] == pytest.approx(2 * 160 * 0.05)


def test_plot_writes_png(result, tmp_path):
    path = tmp_path / "closed_loop.png"
    closed_loop.plot(result, path)
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_run_needs_a_profile():
    with pytest.raises(ValueError, match="dataset and a profile"):
        closed_loop.run(_AlwaysHook(), None, None)
