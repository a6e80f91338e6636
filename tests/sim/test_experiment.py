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
    assert row["object"] == "cup" and row["trial"] == 1  # the subject's last trial is played
    assert row["n_frames"] == 160 and result["protocol"]["max_frames"] == 160
    assert 0.0 <= row["actuation_agreement"] < 1.0
    assert row["success"] == row["controller_success"]
    assert set(result["success_rate"]) == {"oracle", "controller"}
    assert "paper" in result and isinstance(result["notes"], list) and result["notes"]
    # The plotted ADL keeps its full traces; the others only a compact decision trace.
    assert all(len(e["trace"]) == 160 for e in result["episodes"])
    trace = row["decision_trace"]
    assert trace[0]["frame"] == 0 and 10 < len(trace) < 160
    assert {"true_subtask", "actuation", "oracle_actuation", "force_state"} <= set(trace[0])
    assert result["sim_speed"]["sim_s"] == pytest.approx(2 * 160 * 0.05)


class _SafeAtFirst(_AlwaysHook):
    """Fails safe for 30 frames (reason 'warming_up'), then behaves like _AlwaysHook."""

    def step(self, emg, acc, force_state):
        d = super().step(emg, acc, force_state)
        if self.n <= 30:
            class S:
                actuation = "hold"
                safe = True
                reason = "warming_up+low_confidence"
                subtask = None
            return S()
        return d


def test_fail_safe_decisions_are_counted_by_reason():
    from shared_control.data import synthetic

    profile = default_profile()
    data = synthetic.generate(profile, n_subjects=1, n_trials=1, seed=0, adls=["brush_teeth"])
    r = closed_loop.run(_SafeAtFirst(), data, profile, max_frames=60, keep_traces=False)
    row = r["per_adl"]["brush_teeth"]
    assert row["n_safe"] == 30 and row["safe_share"] == pytest.approx(0.5)
    assert row["safe_reasons"] == {"warming_up": 30, "low_confidence": 30}
    assert r["safe_reasons"] == row["safe_reasons"]
    assert all("trace" not in e for e in r["episodes"])


def test_episode_frames_stops_after_the_first_lift():
    from shared_control.sim.closed_loop import episode_frames

    profile = default_profile()
    subs = ["reach_jar"] * 5 + ["grasp_jar"] * 4 + ["lift_jar"] * 3 + ["place_jar"] * 6 + [
        "release_jar"] * 2
    assert episode_frames(profile, "open_jar", subs) == 18
    assert episode_frames(profile, "open_jar", subs, extra_segments=0) == 12
    assert episode_frames(profile, "open_jar", subs[:9]) == 9  # no lift: every frame


def test_plot_writes_png(result, tmp_path):
    path = tmp_path / "closed_loop.png"
    closed_loop.plot(result, path)
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_run_needs_a_profile():
    with pytest.raises(ValueError, match="dataset and a profile"):
        closed_loop.run(_AlwaysHook(), None, None)
