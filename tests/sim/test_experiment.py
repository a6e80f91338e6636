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
            safe = self.n <= 10
            reason = "warming_up" if self.n <= 10 else ""

        return D()


@pytest.fixture(scope="module")
def data():
    from shared_control.data import synthetic

    return synthetic.generate(default_profile(), n_subjects=2, n_trials=2, seed=0,
                              adls=["drink_from_cup"])


@pytest.fixture(scope="module")
def result(data):
    import tempfile

    strip = tempfile.mkdtemp() + "/strip.png"
    return closed_loop.run(data, default_profile(), controller=_AlwaysHook(), max_frames=160,
                           subjects=None, seeds=[0, 1], filmstrip=strip)


def test_run_returns_plain_data(result):
    json.dumps(result)  # JSON-serialisable
    assert result["subjects"] == ["S1", "S2"] and result["seeds"] == [0, 1]
    assert result["n_episodes"] == 2 * 2 * 2  # subjects x seeds x (oracle, controller)
    drivers = [e["driver"] for e in result["episodes"]]
    assert drivers.count("oracle") == drivers.count("controller") == 4
    assert {e["trial"] for e in result["episodes"]} == {1}  # each subject's last trial
    row = result["per_adl"]["drink_from_cup"]
    assert row["object"] == "cup" and row["n_episodes"] == 4
    assert 0.0 <= row["controller_success"] <= 1.0 and 0.0 <= row["oracle_success"] <= 1.0
    assert row["safe_reasons"] == {"warming_up": 40} and result["safe_reasons"] == {
        "warming_up": 40}
    assert row["safe_share"] == pytest.approx(40 / 640)
    assert set(result["success_rate"]) == set(result["drops"]) == set(result["letgo"]) == {
        "oracle", "controller"}
    assert set(result["letgo"]["controller"]) == {"n", "missed", "p50_ms", "p90_ms"}
    assert "paper" in result and isinstance(result["notes"], list) and result["notes"]
    assert [e["driver"] for e in result["traces"]] == ["oracle", "controller"]
    assert all(len(e["trace"]) == 160 for e in result["traces"])
    assert all("trace" not in e for e in result["episodes"])
    trace = row["decision_trace"]
    assert trace[0]["frame"] == 0 and 10 < len(trace) < 160
    assert {"subtask", "actuation", "truth", "force_state", "safe"} <= set(trace[0])
    assert result["sim_speed"]["sim_s"] == pytest.approx(8 * 160 * 0.05)
    # Six frames of the first controller episode (or why not: no OpenGL context).
    if result["filmstrip_error"] is None:
        from PIL import Image

        with Image.open(result["filmstrip"]) as im:
            assert im.size[0] > 3 * 200 and im.size[1] > 2 * 150


def test_n_kernels_and_dim_reach_the_fitted_controller(data, monkeypatch):
    made = []

    class FakeController(_AlwaysHook):
        def __init__(self, profile, **kwargs):
            super().__init__()
            made.append(kwargs)

        def fit(self, dataset):
            self.n_fit = len(dataset.trials)
            return self

    monkeypatch.setattr(closed_loop, "SharedController", FakeController)
    r = closed_loop.run(data, default_profile(), dim=512, n_kernels=84, random_state=3,
                        max_frames=20, keep_traces=False)
    assert made == [{"dim": 512, "n_kernels": 84, "random_state": 3}]  # one user: S1
    assert r["protocol"]["n_kernels"] == 84 and r["traces"] == []


def test_plot_writes_png(result, tmp_path):
    path = tmp_path / "closed_loop.png"
    closed_loop.plot(result, path)
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_bad_arguments(data):
    with pytest.raises(ValueError, match="dataset and a profile"):
        closed_loop.run(None, None)
    with pytest.raises(ValueError, match="not in the dataset"):
        closed_loop.run(data, default_profile(), controller=_AlwaysHook(), subjects=["S7"])
    with pytest.raises(ValueError, match="seeds"):
        closed_loop.run(data, default_profile(), controller=_AlwaysHook(), seeds=0)


def test_letgo_latency_of_an_episode_trace(data):
    # A hand-made trace of a whole trial, gripping throughout: sending the truth lets go at
    # once; holding for the first 10 frames of release_cup is 500 ms late there.
    profile = default_profile()
    trial = data.select(subject="S1", trials=[1]).trials[0]
    rows = [{"subtask": str(s), "force_state": "gripping", "safe": "", "pred_adl": trial.adl,
             "pred_subtask": str(s),
             "actuation": profile.actuation(trial.adl, str(s), "gripping")}
            for s in trial.subtask]
    perfect, missed = closed_loop._letgo(rows, trial, profile)
    assert perfect and set(perfect) == {0.0} and missed == 0
    start = next(f for f, r in enumerate(rows) if r["subtask"] == "release_cup")
    for r in rows[start:start + 10]:
        r["actuation"] = "hold"
    late, missed = closed_loop._letgo(rows, trial, profile)
    assert sorted(late) == [*sorted(perfect)[:-1], 500.0] and missed == 0
    # Never opening in release_cup: missed, at the cap.
    end = next(f for f in range(start, len(rows)) if rows[f]["subtask"] != "release_cup")
    for r in rows[start:end]:
        r["actuation"] = "hold"
    _, missed = closed_loop._letgo(rows, trial, profile)
    assert missed == 1
