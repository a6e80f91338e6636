"""Continuous sessions of the twin: activities back to back with rest between them."""

from __future__ import annotations

import numpy as np
import pytest

from shared_control.data import FORCE_STATES, Session, default_profile
from shared_control.data.synthetic import REST_S, generate, generate_sessions

ADLS = ["open_jar", "drink_from_cup"]


@pytest.fixture(scope="module")
def sessions():
    return generate_sessions(default_profile(), n_subjects=2, n_sessions=2, seed=3,
                             first_trial=4, adls=ADLS)


def test_sessions_hold_unseen_trials_unchanged(sessions):
    profile = default_profile()
    later = generate(profile, n_subjects=2, seed=3, adls=ADLS, trials=[4, 5])
    by_id = {t.id: t for t in later.trials}
    assert [(s.subject, s.session) for s in sessions] == [("S1", 0), ("S1", 1), ("S2", 0),
                                                          ("S2", 1)]
    for s in sessions:
        assert sorted(t.adl for t in s.activities) == sorted(ADLS)
        assert {int(t.trial) for t in s.activities} == {4 + s.session}
        for t, (a, b) in zip(s.activities, s.spans(), strict=True):
            ref = by_id[t.id]
            # the activity's frames are the trial's, bit for bit, and labelled as it
            np.testing.assert_array_equal(s.emg[a:b], ref.emg)
            np.testing.assert_array_equal(s.acc[a:b], ref.acc)
            assert (s.adl[a:b] == t.adl).all()
            np.testing.assert_array_equal(s.subtask[a:b], ref.subtask)
            np.testing.assert_array_equal(s.force_state[a:b], ref.force_state)


def test_rest_is_quiet_empty_handed_and_as_long_as_drawn(sessions):
    lo, hi = REST_S
    for s in sessions:
        rest = s.rest
        assert rest[0] and rest[-1], "a session starts and ends at rest"
        assert (s.adl[rest] == "").all() and (s.subtask[rest] == "").all()
        assert (s.force_state[rest] == FORCE_STATES[0]).all()
        # rest stretches: before, between and after the activities
        edges = np.flatnonzero(np.diff(rest.astype(int))) + 1
        runs = np.split(rest, edges)
        lengths = [len(r) / s.frame_rate_hz for r in runs if r[0]]
        assert len(lengths) == len(s.activities) + 1
        assert all(lo - 0.05 <= x <= hi + 0.05 for x in lengths), lengths
        # the muscles are nearly silent at rest: the median level is far below the activities'
        level = s.emg.mean(axis=1)
        assert np.median(level[rest]) < 0.4 * np.percentile(level[~rest], 5)
        # the segments number every rest and every activity segment once, in order
        assert (np.diff(s.segment) >= 0).all()
        assert np.all(np.diff(s.segment)[np.diff(rest.astype(int)) != 0] == 1)


def test_orders_differ_between_sessions_and_are_reproducible(sessions):
    again = generate_sessions(default_profile(), n_subjects=2, n_sessions=2, seed=3,
                              first_trial=4, adls=ADLS)
    for a, b in zip(sessions, again, strict=True):
        np.testing.assert_array_equal(a.emg, b.emg)
        assert [t.id for t in a.activities] == [t.id for t in b.activities]
    many = generate_sessions(default_profile(), n_subjects=1, n_sessions=8, seed=3,
                             adls=ADLS, rest_s=(1.0, 1.0))
    assert len({tuple(t.adl for t in s.activities) for s in many}) == 2


@pytest.mark.parametrize("kw, match", [
    ({"rest_s": (0.0, 1.0)}, "rest_s"),
    ({"rest_s": (5.0, 2.0)}, "rest_s"),
    ({"rest_s": "long"}, "rest_s"),
    ({"n_sessions": 0}, "n_sessions"),
    ({"first_trial": -1}, "first_trial"),
])
def test_bad_arguments_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        generate_sessions(default_profile(), n_subjects=1, adls=ADLS, **kw)


def test_generate_renders_chosen_trials_as_a_larger_run_does():
    profile = default_profile()
    whole = generate(profile, n_subjects=1, n_trials=3, seed=5, adls=["open_jar"])
    part = generate(profile, n_subjects=1, seed=5, adls=["open_jar"], trials=[2])
    np.testing.assert_array_equal(part.trials[0].emg, whole.trials[2].emg)
    assert part.meta["trials"] == [2]
    with pytest.raises(ValueError, match="trials"):
        generate(profile, n_subjects=1, adls=["open_jar"], trials=[1, 1])


def test_a_session_whose_activity_is_not_its_trial_is_refused(sessions):
    s = sessions[0]
    bad = s.activity.copy()
    a = s.spans()[0][0]
    bad[a] = -1
    with pytest.raises(ValueError, match="does not cover"):
        Session(s.subject, s.session, s.emg, s.acc, s.force_state, s.adl, s.subtask, s.segment,
                bad, s.activities, s.frame_rate_hz)
