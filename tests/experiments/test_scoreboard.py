"""The scoreboard: continuous sessions scored frame by frame, in closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from shared_control.data import default_profile
from shared_control.data.synthetic import generate_sessions
from shared_control.experiments import metrics, scoreboard


@pytest.fixture(scope="module")
def session():
    # trial 2 of the tiny twin's ADLs: held out from the tiny controller (fitted on 0 and 1)
    return generate_sessions(default_profile(), n_subjects=1, n_sessions=1, seed=0,
                             first_trial=2, adls=["open_jar", "drink_from_cup"],
                             rest_s=(3.0, 4.0))[0]


def test_wilson_interval():
    lo, hi = scoreboard.wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-3)
    lo, hi = scoreboard.wilson(95, 100)
    assert lo == pytest.approx(0.8882, abs=1e-3) and hi == pytest.approx(0.9785, abs=1e-3)
    assert np.isnan(scoreboard.wilson(0, 0)).all()


def test_rest_frames_are_scored_against_the_rest_actuation(session):
    profile = default_profile()
    truth = metrics.TrialTruth.from_session(session)
    want = metrics.true_actuations(profile, truth)
    rest = session.rest
    assert {want[i] for i in np.flatnonzero(rest)} == {profile.rest_actuation}
    perfect = metrics.evaluate(metrics.DecisionStream(actuation=want,
                                                      adl=tuple(a or None for a in session.adl),
                                                      subtask=tuple(session.subtask)),
                               truth, profile)
    assert perfect.n_correct == session.n_frames
    # a hand that keeps the activity's last actuation through the rest: every rest frame wrong
    kept = list(want)
    for i in np.flatnonzero(rest)[1:]:
        kept[i] = kept[i - 1] if kept[i - 1] != profile.rest_actuation else "power_grasp"
    adl = [session.adl[i] or "open_jar" for i in range(session.n_frames)]
    m = metrics.evaluate(metrics.DecisionStream(actuation=tuple(kept), adl=tuple(adl)),
                         truth, profile)
    wrong = sum(kept[i] != want[i] for i in range(session.n_frames))
    assert m.n_frames - m.n_correct == wrong > 0.9 * rest.sum()
    assert m.causes["adl"] >= wrong - 1
    # an activity's start and end are transitions with a latency
    n_rest_edges = int(np.sum(np.diff(rest.astype(int)) != 0))
    assert len(perfect.latencies_ms) >= n_rest_edges - 1


@pytest.mark.slow
def test_a_session_in_closed_loop_is_one_stream(tiny_controller, session):
    import gymnasium

    from shared_control.sim import ENV_ID

    profile = default_profile()
    env = gymnasium.make(ENV_ID)
    try:
        r = scoreboard.closed_loop_session(env, tiny_controller, session, profile, seed=0)
    finally:
        env.close()
    assert r["n_stepped"] == session.n_frames  # one controller session, never reset
    m = r["metrics"]
    assert m.n_frames == session.n_frames
    assert [e["adl"] for e in r["episodes"]] == [t.adl for t in session.activities]
    for e in r["episodes"]:
        assert e["played_frames"] <= e["n_frames"]
        assert isinstance(e["strict_success"], bool) and isinstance(e["oracle_drops"], int)
        assert not e["strict_success"] or e["success"]  # strict implies lenient
    # the rest frames of the stream got the rest actuation most of the time
    truth = metrics.TrialTruth.from_session(session)
    rest_right = sum(m.frame_cause[i] == "" for i in np.flatnonzero(session.rest))
    assert rest_right / session.rest.sum() > 0.5
    assert len(truth) == m.n_frames
