"""Tests of the synthetic twin (shared_control.data.synthetic)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shared_control.data import FORCE_STATES, Profile, default_profile, mav
from shared_control.data.synthetic import GENERATOR_VERSION, UNBOUNDED_EXTRA_REPEATS, generate


@pytest.fixture(scope="module")
def profile() -> Profile:
    return default_profile()


@pytest.fixture(scope="module")
def small(profile):
    """One subject, two trials of every ADL of the paper's profile."""
    return generate(profile, n_subjects=1, n_trials=2, seed=3)


def _loop_counts(profile, adl, labels):
    names = list(profile.subtasks(adl))
    counts = {}
    for k, lp in enumerate(profile.loops(adl)):
        run = names[names.index(lp.first) : names.index(lp.last) + 1]
        # a run is performed n times in a row: count the occurrences of its first sub-task
        counts[k] = labels.count(run[0])
    return counts


def test_counts_ids_and_meta(profile):
    ds = generate(profile, n_subjects=2, n_trials=3, seed=1, adls=["open_jar", "comb_hair"])
    assert len(ds) == 2 * 2 * 3
    assert ds.subjects == ("S1", "S2")
    assert ds.adls == ("open_jar", "comb_hair")
    assert sorted({t.trial for t in ds}) == [0, 1, 2]
    assert ds.profile is profile
    assert ds.meta["seed"] == 1
    assert ds.meta["difficulty"] == 1.0
    assert ds.meta["version"] == GENERATOR_VERSION
    json.dumps(ds.meta)


def test_shapes_and_values(small, profile):
    assert len(small) == len(profile.adls) * 2
    for t in small:
        n = t.n_frames
        assert t.emg.shape == (n, 59)
        assert t.acc.shape == (n, 3)
        assert t.frame_rate_hz == 20.0
        assert np.isfinite(t.emg).all() and (t.emg > 0).all()
        # MAV of mV-scale EMG: a noise floor of microvolts, bursts of tens to hundreds of uV
        assert 0.0005 < np.percentile(t.emg, 5) and np.percentile(t.emg, 99) < 1.0
        assert (t.acc >= 0).all() and t.acc.max() < 4.0
        # gravity is always there: the three axes together carry about 1 g
        norm = np.linalg.norm(t.acc, axis=1)
        assert 0.6 < np.median(norm) < 1.4
        assert t.raw_emg is None and t.raw_acc is None


def test_sequences_follow_habitual_order_and_last_rep(small, profile):
    from shared_control.data.synthetic import _movable

    deviated = 0
    for t in small:
        labels = t.labels()
        counts = _loop_counts(profile, t.adl, labels)
        for k, lp in enumerate(profile.loops(t.adl)):
            assert lp.min_repeats <= counts[k] <= lp.max_repeats
        expected = profile.habitual_segments(t.adl, counts)
        got = [(s.label, s.last_rep) for s in t.segments()]
        # departures from the habit only move or drop steps outside the loops
        movable = set(_movable(profile, t.adl))
        assert [g for g in got if g[0] not in movable] == [
            e for e in expected if e[0] not in movable]
        assert {g[0] for g in got} <= {e[0] for e in expected}
        deviated += got != expected
        assert set(labels) <= set(profile.subtasks(t.adl))
        # last_rep is constant per segment and matches the per-frame labels
        for s in t.segments():
            assert (t.last_rep[s.start : s.stop] == s.last_rep).all()
        if not profile.loops(t.adl):
            assert not t.last_rep.any()
    assert deviated >= 1  # the user is not a metronome: some trials leave the habitual order


def test_no_habit_deviations_at_difficulty_zero(profile):
    ds = generate(profile, n_subjects=2, n_trials=3, seed=1, difficulty=0.0, segment_frames=20)
    for t in ds:
        counts = _loop_counts(profile, t.adl, t.labels())
        assert [(s.label, s.last_rep) for s in t.segments()] == profile.habitual_segments(
            t.adl, counts)


def test_habit_deviations_cost_the_ideal_dbn_a_few_points(profile):
    from shared_control.intent import IntentModel

    ds = generate(profile, n_subjects=1, n_trials=5, seed=0, segment_frames=20)
    seqs, inds = ds.sequences(), ds.indicators()
    acc = []
    for k in range(5):
        train = [i for i, t in enumerate(ds) if t.trial != k]
        test = [i for i, t in enumerate(ds) if t.trial == k]
        m = IntentModel().fit([seqs[i] for i in train], [inds[i] for i in train])
        for i in test:
            adl, labels = seqs[i]
            for j in range(1, len(labels)):
                acc.append(m.predict_next(adl, labels[j - 1], inds[i][j - 1]) == labels[j])
    assert 0.8 < np.mean(acc) < 0.99


def test_loop_repeats_vary_and_stay_in_bounds(profile):
    ds = generate(profile, n_subjects=1, n_trials=12, seed=0, adls=["open_jar"],
                  segment_frames=20)
    lp = profile.loops("open_jar")[0]
    counts = [_loop_counts(profile, "open_jar", t.labels())[0] for t in ds]
    assert min(counts) >= lp.min_repeats and max(counts) <= lp.max_repeats
    assert len(set(counts)) >= 3


def test_segment_durations(small):
    lengths = np.array([s.stop - s.start for t in small for s in t.segments()])
    assert 75 <= np.median(lengths) <= 130  # 100 frames x the subject's speed
    assert lengths.min() >= 50 and lengths.max() <= 160


def test_determinism_and_subsets(profile):
    a = generate(profile, n_subjects=2, n_trials=2, seed=7, adls=["open_jar", "brush_teeth"])
    b = generate(profile, n_subjects=2, n_trials=2, seed=7, adls=["open_jar", "brush_teeth"])
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x == y
    # a subset (fewer subjects, trials, ADLs) gives identical trials
    c = generate(profile, n_subjects=1, n_trials=1, seed=7, adls=["brush_teeth"])
    ref = a.select(subject="S1", adl="brush_teeth", trials=0)[0]
    assert c[0] == ref
    # the movements and force states do not depend on the number of EMG channels
    e = generate(profile, n_subjects=1, n_trials=1, seed=7, adls=["brush_teeth"], n_channels=8)
    assert np.array_equal(e[0].acc, ref.acc) and np.array_equal(e[0].force_state, ref.force_state)
    # another seed gives other signals
    d = generate(profile, n_subjects=1, n_trials=1, seed=8, adls=["brush_teeth"])
    assert not np.array_equal(d[0].acc[:50], ref.acc[:50])


def test_force_states_consistent_with_contact(small, profile):
    allowed = set(FORCE_STATES)
    seen = set()
    for t in small:
        assert set(t.force_state.tolist()) <= allowed
        seen |= set(t.force_state.tolist())
        fs = t.force_state
        # slipping happens only while gripping: its neighbours are slipping or gripping
        slip = np.flatnonzero(fs == "slipping")
        for i in slip:
            for j in (i - 1, i + 1):
                if 0 <= j < len(fs):
                    assert fs[j] in ("slipping", "gripping")
        prev = "no_contact"
        for s in t.segments():
            spec = profile.subtask_spec(t.adl, s.label)
            states = fs[s.start : s.stop]
            if spec.hints.get("contact") is False:
                # no grip without contact; only a brief touch (letting go, pressing)
                assert not np.isin(states, ["gripping", "slipping"]).any()
                assert (states == "touch").sum() <= 0.5 * len(states)
            elif spec.hints.get("contact") is True:
                assert (states != "no_contact").any()
                if prev == "no_contact":
                    # approach, then first contact is a touch before the grip
                    first = states[states != "no_contact"][0]
                    assert first == "touch"
                    k = int(np.flatnonzero(states != "no_contact")[0])
                    assert (states[:k] == "no_contact").all()
                    assert "gripping" in states[k:].tolist()
            prev = str(states[-1])
    assert seen == allowed


def test_force_independent_subtasks_get_plausible_states(small, profile):
    for t in small:
        for s in t.segments():
            if not profile.is_force_independent(t.adl, s.label):
                continue
            states = t.force_state[s.start : s.stop]
            if s.label.startswith(("reach", "bend")):
                assert (states == "no_contact").all()
            if s.label.startswith("release"):
                # letting go: maybe a short touch at the start, then free
                assert states[-1] == "no_contact"
                k = np.flatnonzero(states == "touch")
                assert k.size == 0 or k.max() < 10


def test_raw_signals_match_frames(profile):
    ds = generate(profile, n_subjects=1, n_trials=2, seed=2, adls=["comb_hair"], raw=True,
                  raw_subset=1)
    t0, t1 = ds[0], ds[1]
    assert t1.raw_emg is None and t1.raw_acc is None
    assert t0.raw_rate_hz == 1000.0
    assert t0.raw_emg.shape == (t0.n_frames * 50, 59)
    assert t0.raw_acc.shape == (t0.n_frames * 50, 3)
    np.testing.assert_allclose(mav(t0.raw_emg, 1000), t0.emg, rtol=1e-9, atol=1e-12)
    assert np.abs(mav(t0.raw_acc, 1000) - t0.acc).max() < 0.02
    # EMG raw is a zero-mean oscillation, not the envelope
    assert abs(t0.raw_emg.mean()) < 0.1 * np.abs(t0.raw_emg).mean()
    # the frames do not depend on whether raw signals were rendered
    plain = generate(profile, n_subjects=1, n_trials=1, seed=2, adls=["comb_hair"])
    assert np.array_equal(plain[0].emg, t0.emg) and np.array_equal(plain[0].acc, t0.acc)
    listed = generate(profile, n_subjects=1, n_trials=2, seed=2, adls=["comb_hair"], raw=True,
                      raw_subset=[("S1", "comb_hair", 1)])
    assert listed[0].raw_emg is None and listed[1].raw_emg is not None


def _nc_accuracy(ds):
    """Leave-one-trial-out nearest centroid of log mean EMG per channel over 100-frame windows."""
    feats = {}
    for t in ds:
        starts = range(0, t.n_frames - 100 + 1, 40)
        feats[t.trial, t.adl] = np.stack([np.log(t.emg[s : s + 100].mean(0)) for s in starts])
    trials = sorted({k[0] for k in feats})
    adls = sorted({k[1] for k in feats})
    hits = total = 0
    for k in trials:
        cent = np.stack(
            [np.concatenate([feats[j, a] for j in trials if j != k]).mean(0) for a in adls]
        )
        for ai, a in enumerate(adls):
            x = feats[k, a]
            pred = np.argmin(((x[:, None, :] - cent[None]) ** 2).sum(-1), axis=1)
            hits += int((pred == ai).sum())
            total += len(x)
    return hits / total


def test_difficulty_scales_nuisance(profile):
    kw = dict(n_subjects=1, n_trials=3, seed=5, adls=["open_jar", "drink_from_cup", "comb_hair"])
    easy = _nc_accuracy(generate(profile, difficulty=0.0, **kw))
    hard = _nc_accuracy(generate(profile, difficulty=2.0, **kw))
    assert easy > hard + 0.1
    assert easy > 0.9


def test_last_rep_cue_in_emg(profile):
    ds = generate(profile, n_subjects=1, n_trials=2, seed=4, difficulty=0.0, adls=["open_jar"])
    first_half, second_half = [], []
    for t in ds:
        segs = [s for s in t.segments() if s.label == "untwist"]
        last = [s for s in segs if s.last_rep]
        other = [s for s in segs if not s.last_rep]
        assert len(last) == 1 and other
        for s in (last[0], other[0]):
            mid = (s.start + s.stop) // 2
            first_half.append(t.emg[s.start + 30 : mid].mean(0))
            second_half.append(t.emg[mid + 10 : s.stop - 10].mean(0))
    # last vs non-last: the second halves differ much more than the first halves
    d1 = np.linalg.norm(first_half[0] - first_half[1]) + np.linalg.norm(
        first_half[2] - first_half[3])
    d2 = np.linalg.norm(second_half[0] - second_half[1]) + np.linalg.norm(
        second_half[2] - second_half[3])
    assert d2 > 2 * d1


def test_profile_without_hints_and_unbounded_loop():
    prof = Profile.from_dict({
        "name": "mine",
        "actuations": ["open_hand", "power_grasp", "tighten_grip", "hold", "release"],
        "safe_actuation": "hold",
        "adl": [{
            "name": "water_plants",
            "subtask": [
                {"name": "reach_can", "actuation": "open_hand"},
                {"name": "grasp_can", "actuation": {
                    "no_contact": "open_hand", "touch": "power_grasp",
                    "slipping": "tighten_grip", "gripping": "hold"}},
                {"name": "pour_water", "actuation": {
                    "no_contact": "open_hand", "touch": "power_grasp",
                    "slipping": "tighten_grip", "gripping": "hold"}},
                {"name": "frobnicate", "actuation": "hold"},
                {"name": "release_can", "actuation": "release"},
            ],
            "loop": [{"first": "pour_water", "last": "frobnicate", "min_repeats": 2}],
        }],
    })
    ds = generate(prof, n_subjects=1, n_trials=6, seed=0, n_channels=8, segment_frames=30)
    lp = prof.loops("water_plants")[0]
    for t in ds:
        assert t.emg.shape[1] == 8
        n = _loop_counts(prof, "water_plants", t.labels())[0]
        assert lp.min_repeats <= n <= lp.min_repeats + UNBOUNDED_EXTRA_REPEATS
        assert [(s.label, s.last_rep) for s in t.segments()] == prof.habitual_segments(
            "water_plants", {0: n})
    # the generator reads the names: reaching has no contact, grasping grips
    t = ds[0]
    assert (t.force_state[t.subtask == "reach_can"] == "no_contact").all()
    assert (t.force_state[t.subtask == "grasp_can"] == "gripping").any()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_subjects": 0},
        {"n_subjects": 1.5},
        {"n_trials": 0},
        {"n_trials": True},
        {"seed": -1},
        {"seed": "a"},
        {"difficulty": -0.1},
        {"difficulty": float("nan")},
        {"difficulty": 6.0},
        {"difficulty": "hard"},
        {"n_channels": 0},
        {"n_channels": 65},
        {"raw": "yes"},
        {"raw": True, "raw_subset": [("S9", "open_jar", 0)]},
        {"raw": True, "raw_subset": ["S1"]},
        {"raw": True, "raw_subset": -1},
        {"adls": ["no_such_adl"]},
        {"adls": []},
        {"segment_frames": 5},
    ],
)
def test_bad_arguments_raise_value_error(profile, kwargs):
    args = {"n_subjects": 1, "n_trials": 1, "adls": ["open_jar"], **kwargs}
    with pytest.raises(ValueError):
        generate(profile, **args)


def test_bad_profile_raises_value_error():
    with pytest.raises(ValueError):
        generate(42)


def test_round_trip_through_dataset_file(profile, tmp_path):
    from shared_control.data import Dataset

    ds = generate(profile, n_subjects=1, n_trials=1, seed=9, adls=["tie_shoelaces"])
    path = tmp_path / "twin.h5"
    ds.save(path)
    back = Dataset.load(path)
    assert back.meta["seed"] == 9 and back.meta["version"] == GENERATOR_VERSION
    assert back[0] == ds[0]
