"""The real layers behind the controller, end to end on a tiny synthetic dataset.

1 subject, 2 ADLs, 3 trials, D = 1024, 168 MiniRocket kernels: small enough for seconds, big
enough that the whole chain (HDC EMG encoder, MiniRocket, DBN, recall) runs for real.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from control_fakes import WindowStream
from model_edits import leaves as state_leaves

from shared_control import state
from shared_control.control import (
    ActuationPolicy,
    ADLFilter,
    ADLHysteresis,
    FrameTracker,
    SegmentTracker,
    SharedController,
    fit_layers,
    replay,
)
from shared_control.control._policy import opening_actuations
from shared_control.control._trackers import AdlView
from shared_control.control._windows import (
    HOLD_CONFIRM_FRAMES,
    current_windows,
    held_so_far,
    segment_windows,
)
from shared_control.data import Dataset, Profile, Trial
from shared_control.errors import DataFormatError, ModelFormatError, UnknownLabelError
from shared_control.experiments import integration
from shared_control.recognition import SubtaskClassifier

ADLS = ["open_jar", "drink_from_cup"]
DIM = 1024
N_KERNELS = 168


@pytest.fixture(scope="module")
def profile(tiny_profile):
    return tiny_profile


@pytest.fixture(scope="module")
def dataset(tiny_twin):
    return tiny_twin


@pytest.fixture(scope="module")
def fitted(tiny_controller):
    # the session's controller (tests/conftest.py): fitted once for every module that uses it
    return tiny_controller


@pytest.fixture(scope="module")
def decisions(fitted, dataset):
    trial = dataset.select(trials=[2], adl="open_jar").trials[0]
    return trial, list(replay(fitted, trial))


def test_replay_gives_one_valid_decision_per_frame(profile, fitted, decisions):
    trial, out = decisions
    assert len(out) == trial.n_frames
    assert [d.frame for d in out] == list(range(trial.n_frames))
    assert all(d.actuation in profile.actuations for d in out)
    # the warm-up lasts warmup_frames, or the EMG encoder's n-gram when that is longer
    warm = max(fitted.warmup_frames, fitted.layers_.min_emg_frames)
    assert all(d.safe and d.reason == "warming_up" for d in out[:warm - 1])
    assert out[warm - 1].reason != "warming_up"
    # while it warms up with nothing in the hand, the hand opens as five of the six ADLs
    # begin (their reaches); on a contact it holds
    for d in out[:warm - 1]:
        assert d.actuation == ("open_hand" if d.force_state == "no_contact" else "hold")
    assert any(d.force_state == "no_contact" for d in out[:warm - 1])
    # after the warm-up the ADL recognizer answers on the partial EMG window, and the
    # sub-task is the DBN's first one until the classifier has a full window
    assert all(d.adl in ADLS and d.subtask is not None for d in out[warm - 1:100])
    live = [d for d in out[100:] if not d.safe]
    assert len(live) > trial.n_frames // 2
    assert all(d.adl in ADLS and d.subtask in profile.subtasks(d.adl) for d in live)
    # the actuation is layer 3's answer for the decided (ADL, sub-task, force state) (at this
    # small D the recall itself is noisy: 212 items exceed a 1024-bit program vector)
    rec = fitted.layers_.recall_model
    assert all(d.actuation == rec.recall(d.adl, d.subtask, d.force_state)[0] for d in live)
    # layers 1 + 2 track the truth far above chance (1 / 17 sub-tasks)
    hits = np.mean([d.adl == trial.adl and d.subtask == trial.subtask[d.frame] for d in live])
    assert hits > 0.3, hits


def test_save_load_round_trip_gives_identical_decisions(tmp_path, fitted, decisions):
    trial, out = decisions
    fitted.save(tmp_path / "ctrl")
    loaded = SharedController.load(tmp_path / "ctrl")
    again = list(replay(loaded, trial))
    assert [d.to_dict() for d in again] == [d.to_dict() for d in out]
    assert loaded.subtask_tracker_.get_params() == fitted.subtask_tracker_.get_params()


def _saved(tmp_path, fitted, name="c"):
    d = tmp_path / name
    fitted.save(d)
    return d


def _files(d):
    return sorted(p for p in d.iterdir() if p.is_file())


def test_tampered_or_truncated_directory_is_a_model_format_error(tmp_path, fitted):
    d = _saved(tmp_path, fitted, "probe")
    for i, name in enumerate(p.name for p in _files(d)):
        for how in ("flip", "truncate", "remove"):
            t = _saved(tmp_path, fitted, f"{how}{i}")
            f = t / name
            data = f.read_bytes()
            if how == "flip":
                b = bytearray(data)
                b[len(b) // 2] ^= 0xFF
                f.write_bytes(bytes(b))
            elif how == "truncate":
                f.write_bytes(data[: len(data) // 2])
            else:
                f.unlink()
            with pytest.raises(ModelFormatError):
                SharedController.load(t)
    with pytest.raises(ModelFormatError):
        SharedController.load(tmp_path / "does-not-exist")


def _set(meta, path, value):
    for k in path[:-1]:
        meta = meta[k]
    meta[path[-1]] = value


def test_whatever_loads_steps(tmp_path, fitted, decisions):
    # Consistent edits (the manifest rewritten by the state container itself): every loaded
    # parameter and array is validated, so a model that loads can always step.
    trial, _ = decisions
    d = _saved(tmp_path, fitted, "edit")
    meta, arrays = state.load_state(d, kind="SharedController")
    leaves = [p for p, v in state_leaves(meta) if not isinstance(v, str)]
    rng = np.random.default_rng(0)
    picks = [leaves[i] for i in rng.choice(len(leaves), size=min(40, len(leaves)),
                                            replace=False)]
    n_rejected = 0
    for k, path in enumerate(picks):
        for bad in (None, -1, 0, 1e300):
            m = copy.deepcopy(meta)
            _set(m, path, bad)
            t = tmp_path / f"e{k}_{bad}"
            state.save_state(t, m, arrays, kind="SharedController")
            try:
                ctrl = SharedController.load(t)
            except ModelFormatError:
                n_rejected += 1
                continue
            session = ctrl.session()
            for f in range(0, trial.n_frames, 7):
                session.step(trial.emg[f], trial.acc[f], str(trial.force_state[f]))
    assert n_rejected > 0
    # arrays: a wrong shape, a wrong dtype and a NaN, each in turn
    for key in sorted(arrays)[:: max(1, len(arrays) // 12)]:
        for how in ("shape", "dtype", "nan"):
            a = dict(arrays)
            v = np.asarray(a[key])
            if how == "shape":
                a[key] = v.reshape(-1)[:-1] if v.size > 1 else np.zeros(3, v.dtype)
            elif how == "dtype":
                a[key] = v.astype(np.complex128)
            elif v.dtype.kind == "f":
                a[key] = np.where(np.arange(v.size).reshape(v.shape) == 0, np.nan, v)
            else:
                continue
            t = tmp_path / f"a_{key.replace('/', '_')}_{how}"
            try:
                state.save_state(t, meta, a, kind="SharedController")
            except (ValueError, TypeError):
                continue  # the container refuses to write it at all
            with pytest.raises(ModelFormatError):
                SharedController.load(t)


def test_fit_rejects_trials_outside_the_profile(profile, dataset):
    d = profile.to_dict()
    d["adl"] = [a for a in d["adl"] if a["name"] != "drink_from_cup"]
    small = Profile.from_dict(d)
    with pytest.raises(UnknownLabelError, match="drink_from_cup"):
        SharedController(small, dim=DIM, n_kernels=N_KERNELS).fit(dataset)


def test_fit_rejects_trials_shorter_than_the_window(profile, dataset):
    w = max(t.n_frames for t in dataset.trials) + 1
    with pytest.raises(DataFormatError, match=f"at least {w}"):
        SharedController(profile, dim=DIM, n_kernels=N_KERNELS, window_frames=w,
                         warmup_frames=20).fit(dataset.select(trials=[0]))


def test_open_ended_loop_fits_and_streams(profile, dataset):
    d = profile.to_dict()
    for a in d["adl"]:
        for loop in a.get("loop", []):
            loop.pop("max_repeats", None)
    open_ended = Profile.from_dict(d)
    assert any(lp.max_repeats is None for a in open_ended.adls for lp in open_ended.loops(a))
    ctrl = SharedController(open_ended, dim=DIM, n_kernels=N_KERNELS, random_state=0,
                            subtask_tracker=SegmentTracker()).fit(dataset.select(trials=[0, 1]))
    trial = dataset.select(trials=[2], adl="open_jar").trials[0]
    out = list(replay(ctrl, trial))
    assert len(out) == trial.n_frames and not out[-1].reason.startswith("warming")


def test_compiled_subtask_equals_subtask_classifier(profile, dataset):
    trials = dataset.select(adl="open_jar").trials
    X = np.concatenate([segment_windows(t)[0] for t in trials[:2]])
    y = np.concatenate([[s.label for s in t.segments()] for t in trials[:2]])
    clf = SubtaskClassifier(n_kernels=N_KERNELS, random_state=0).fit(X, y)
    fast = clf.compile(profile.subtasks("open_jar"))
    Xt = segment_windows(trials[2])[0]
    cols = [profile.subtasks("open_jar").index(c) for c in clf.classes_]
    np.testing.assert_allclose(fast.predict_proba(Xt)[:, cols], clf.predict_proba(Xt),
                               atol=1e-9)


def test_stream_indicator_states_match_the_recognizer(fitted, dataset, profile):
    rec = fitted.layers_.adl_recognizer
    t = dataset.select(trials=[2], adl="open_jar").trials[0]
    _, emg, segs = segment_windows(t)
    labels = profile.subtasks("open_jar")
    for i in (3, len(segs) // 2, len(segs) - 2):
        got = rec.indicator_states(emg[i], "open_jar", labels)
        want = [rec.predict_last_rep_proba(emg[i], adl="open_jar", subtask=s) for s in labels]
        np.testing.assert_allclose(got, want, atol=1e-12)
        stream = rec.stream(emg.shape[2])
        for f in emg[i].T:
            stream.push(f)
        np.testing.assert_allclose(stream.indicator_states("open_jar", labels), got,
                                   atol=1e-12)


def test_integration_experiment_runs_and_plots(tmp_path, profile, dataset):
    small = dataset.select(adl="open_jar", trials=[0, 1])
    res = integration.run(small, profile, dim=DIM, n_kernels=N_KERNELS, max_stream_trials=1)
    json.dumps(res)  # plain data
    for k in ("ideal", "integrated", "corrected", "ideal_emg_indicator"):
        assert 0.0 <= res[k]["mean"] <= 1.0
        assert set(res[k]["per_adl"]) == {"open_jar"}
    assert res["loss"]["integrated"] == pytest.approx(
        res["ideal"]["mean"] - res["integrated"]["mean"])
    st = res["actuation"]["streaming"]
    assert st["subject"] == "S1" and 0 < st["corrected"]["frames"]
    assert res["paper"]["integration_loss"] == 0.10
    integration.plot(res, tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 1000


def test_current_windows_are_labelled_by_their_last_frame(dataset):
    trial = dataset.trials[0]
    acc, labels = current_windows(trial, 100, 20)
    stops = list(range(100, trial.n_frames + 1, 20))
    assert acc.shape == (len(stops), 3, 100)
    assert labels == [str(trial.subtask[f - 1]) for f in stops]
    np.testing.assert_array_equal(acc[1], trial.acc[20:120].T)


def test_current_windows_add_the_first_frames_of_every_later_subtask(dataset):
    trial = dataset.trials[0]
    sub = np.asarray(trial.subtask)
    starts = [int(s) for s in np.flatnonzero(sub[1:] != sub[:-1]) + 1]
    regular = set(range(100, trial.n_frames + 1, 20))
    onsets = {f for s in starts for f in range(s + 1, s + 4) if 100 <= f <= trial.n_frames}
    assert onsets - regular, "the trial has no onset window off the regular grid"
    acc, labels = current_windows(trial, 100, 20, onset_frames=3)
    ends = sorted(regular | onsets)
    assert acc.shape == (len(ends), 3, 100)
    assert labels == [str(trial.subtask[f - 1]) for f in ends]
    # an onset window ends within its sub-task's first 3 frames and carries the new label
    s = next(s for s in starts if s + 1 >= 100)
    i = ends.index(s + 1)
    assert labels[i] == str(sub[s]) != str(sub[s - 1])
    np.testing.assert_array_equal(acc[i], trial.acc[s + 1 - 100:s + 1].T)
    _, base_labels = current_windows(trial, 100, 20, onset_frames=0)
    assert base_labels == [str(trial.subtask[f - 1]) for f in sorted(regular)]
    with pytest.raises(ValueError, match="onset_frames"):
        current_windows(trial, 100, 20, onset_frames=-1)


def test_onset_windows_teach_the_subtask_classifier_the_new_subtask(profile, dataset, fitted):
    train = dataset.select(trials=[0, 1])
    onset = fitted
    assert onset.subtask_tracker_.onset_frames == 3
    assert onset.layer_params()["subtask_onset_frames"] == 3
    plain = SharedController(profile, dim=DIM, n_kernels=N_KERNELS, random_state=0,
                             subtask_tracker=FrameTracker(onset_frames=0)).fit(train)
    gain = []  # posterior of the new sub-task, with the onset windows minus without
    for t in train.trials:
        sub = np.asarray(t.subtask)
        labels = list(plain.subtasks_[t.adl])
        for s in np.flatnonzero(sub[1:] != sub[:-1]) + 1:
            j = labels.index(str(sub[s]))
            for f in range(max(s + 1, 100), min(s + 4, t.n_frames + 1)):
                window = t.acc[f - 100:f]
                gain.append(onset.layers_.subtask_proba(t.adl, window)[j]
                            - plain.layers_.subtask_proba(t.adl, window)[j])
    assert len(gain) >= 10
    assert np.mean(gain) > 0.05
    with pytest.raises(ValueError, match="subtask_onset_frames"):
        fit_layers(profile, train, dim=DIM, n_kernels=N_KERNELS, subtask_onset_frames=-1)


def test_the_onset_windows_of_an_earlier_file_go_to_its_frame_tracker(tmp_path, fitted):
    # Earlier versions kept them in the controller, and files before them had none.
    d = _saved(tmp_path, fitted, "onset")
    assert SharedController.load(d).subtask_tracker_.onset_frames == 3
    meta, arrays = state.load_state(d, kind="SharedController")
    for saved, want in ((2, 2), (None, 0)):
        old = copy.deepcopy(meta)
        del old["params"]["subtask_tracker"]["params"]["onset_frames"]
        if saved is not None:
            old["params"]["subtask_onset_frames"] = saved
        state.save_state(tmp_path / f"old{saved}", old, arrays, kind="SharedController")
        loaded = SharedController.load(tmp_path / f"old{saved}")
        assert loaded.subtask_tracker_.onset_frames == want


def test_removed_options_load_at_their_fixed_values_and_are_refused_otherwise(tmp_path,
                                                                               fitted):
    # A file of an earlier version carries options this one no longer has: at the value
    # they now always have the model loads and decides as saved; any other value is refused.
    d = _saved(tmp_path, fitted, "removed")
    meta, arrays = state.load_state(d, kind="SharedController")
    trial_free = copy.deepcopy(meta)
    p = trial_free["params"]
    p.update(first_subtask=True, frame_rate_hz=20.0, recall_variant="two_pv",
             acc_adl_kernels=2000, emg_subtask_frames=5, subtask_cv="windows",
             subtask_window_frames=None)
    p["subtask_tracker"]["params"].update(evidence_weight=1.0, boundary_weight=0.0,
                                          floor=0.01, durations="gamma")
    p["adl_tracker"]["params"].update(exponent=1.0, change_confidence=0.999)
    p["actuation_policy"]["params"].update(dwell_frames=1, warmup="prior")
    p["sensor_check"]["params"].update(acc_limit_g=8.0)
    del trial_free["layers"]["frame_rate_hz"]
    state.save_state(tmp_path / "old", trial_free, arrays, kind="SharedController")
    old = SharedController.load(tmp_path / "old")
    assert old.frame_rate_hz_ == 20.0
    assert old.subtask_tracker_.get_params() == fitted.subtask_tracker_.get_params()
    for where, name, value in (("params", "first_subtask", False),
                               ("subtask_tracker", "boundary_weight", 1.0),
                               ("adl_tracker", "exponent", 0.5),
                               ("actuation_policy", "dwell_frames", 2),
                               ("sensor_check", "emg_tolerance", 0.1)):
        bad = copy.deepcopy(trial_free)
        target = bad["params"] if where == "params" else bad["params"][where]["params"]
        target[name] = value
        state.save_state(tmp_path / name, bad, arrays, kind="SharedController")
        with pytest.raises(ModelFormatError, match=rf"{name}={value!r}"):
            SharedController.load(tmp_path / name)


def test_the_cv_choice_reaches_each_classifier(profile, dataset, monkeypatch):
    seen = []
    fit = SubtaskClassifier.fit

    def spy(self, X, y, groups=None):
        seen.append((int(self.n_kernels), groups is not None and len(set(groups)) > 1))
        return fit(self, X, y, groups)

    monkeypatch.setattr(SubtaskClassifier, "fit", spy)
    train = dataset.select(trials=[0, 1])
    kw = dict(dim=DIM, n_kernels=N_KERNELS, recent_kernels=84, acc_adl_kernels=252,
              emg_subtask_frames=None, random_state=0)
    fit_layers(profile, train, **kw)  # the defaults: trials for the sub-task classifiers
    assert sorted(seen) == sorted([(N_KERNELS, True)] * len(ADLS) + [(84, True)] * len(ADLS)
                                  + [(252, False)])
    seen.clear()
    fit_layers(profile, train, subtask_cv="windows", acc_adl_cv="trials", **kw)
    assert sorted(seen) == sorted([(N_KERNELS, False)] * len(ADLS) + [(84, False)] * len(ADLS)
                                  + [(252, True)])
    for name in ("subtask_cv", "acc_adl_cv"):
        with pytest.raises(ValueError, match=name):
            fit_layers(profile, train, **{name: "folds"}, **kw)


def test_held_so_far_needs_a_confirmed_hold():
    n = HOLD_CONFIRM_FRAMES
    fs = ["no_contact", "touch"] + ["gripping"] * (n - 1) + ["touch"] + ["slipping"] * n + [
        "no_contact"]
    got = held_so_far(fs)
    first = 2 * n + 1  # the n-th frame of the second run of held frames
    assert got.tolist() == [False] * first + [True] * (len(fs) - first)
    assert not held_so_far(["gripping"] * (n - 1)).any()


def test_hold_counts_are_fitted_saved_and_checked(tmp_path, profile, dataset, fitted):
    layers = fitted.layers_
    # open_jar: the reach comes before any hold, the carrying steps after it
    lik = layers.held_likelihood("open_jar")
    names = list(profile.subtasks("open_jar"))
    assert lik.shape == (len(names), 2)
    np.testing.assert_allclose(lik.sum(axis=1), 1.0)
    assert lik[names.index("reach_jar"), 0] > 0.9 and lik[names.index("lift_jar"), 1] > 0.9
    train = dataset.select(trials=[0, 1], adl="open_jar")
    assert layers.per_adl["open_jar"].held_counts.sum() == sum(t.n_frames for t in train)
    d = _saved(tmp_path, fitted, "held")
    loaded = SharedController.load(d)
    np.testing.assert_array_equal(loaded.layers_.held_likelihood("open_jar"), lik)
    meta, arrays = state.load_state(d, kind="SharedController")
    key = next(p for p, _ in state_leaves(meta) if "held_counts" in p)[:-2]
    for i, bad in enumerate(([[1.0, 2.0, 3.0]] * len(names), [[-1.0, 1.0]] * len(names),
                             "x")):
        m = copy.deepcopy(meta)
        _set(m, key, bad)
        state.save_state(tmp_path / f"bad{i}", m, arrays, kind="SharedController")
        with pytest.raises(ModelFormatError, match=r"hold counts|held_counts"):
            SharedController.load(tmp_path / f"bad{i}")


def test_recent_motion_classifiers_are_fitted_saved_and_checked(tmp_path, profile, fitted,
                                                                dataset):
    layers = fitted.layers_
    assert layers.recent_window_frames == 30
    assert all(layers.per_adl[a].recent is not None for a in ADLS)
    trial = dataset.select(trials=[2], adl="open_jar").trials[0]
    window = trial.acc[200:300]
    p = layers.recent_subtask_proba("open_jar", window)
    assert p.shape == (len(profile.subtasks("open_jar")),)
    np.testing.assert_allclose(p.sum(), 1.0)
    # the stream gives what the whole-window transform gives
    st = layers.recent_subtask_stream("open_jar", 5)
    st.fill(window[:-5])
    for f in window[-5:]:
        st.push(f)
    np.testing.assert_allclose(st.predict_proba(), p, rtol=1e-9, atol=1e-12)
    d = _saved(tmp_path, fitted, "recent")
    loaded = SharedController.load(d).layers_
    np.testing.assert_array_equal(loaded.recent_subtask_proba("open_jar", window), p)
    np.testing.assert_array_equal(loaded.recent_class_prior("open_jar"),
                                  layers.recent_class_prior("open_jar"))
    meta, arrays = state.load_state(d, kind="SharedController")
    key = next(p for p, _ in state_leaves(meta) if "recent_priors" in p)[:-1]
    for i, bad in enumerate(([0.5, 0.5], "x")):
        m = copy.deepcopy(meta)
        _set(m, key, bad)
        state.save_state(tmp_path / f"bad{i}", m, arrays, kind="SharedController")
        with pytest.raises(ModelFormatError, match="recent_priors"):
            SharedController.load(tmp_path / f"bad{i}")
    m = copy.deepcopy(meta)
    _set(m, next(p for p, _ in state_leaves(meta) if p[-1] == "recent_window_frames"), 4)
    state.save_state(tmp_path / "badw", m, arrays, kind="SharedController")
    with pytest.raises(ModelFormatError, match="recent_window_frames"):
        SharedController.load(tmp_path / "badw")


def test_levers_stream_valid_decisions_on_the_same_layers(profile, fitted, decisions):
    trial, base = decisions
    layers = fitted.layers_
    assert layers.acc_adl_model is not None and layers.duration_std("open_jar") is not None
    ctrl = SharedController.from_layers(
        profile, layers, dim=DIM,
        subtask_tracker=FrameTracker(force_weight=0.5, recent_weight=0.0),
        adl_tracker=ADLFilter(acc_weight=0.5),
        actuation_policy=ActuationPolicy(protect_grip=True, release_confidence=0.5))
    out = list(replay(ctrl, trial))
    assert len(out) == trial.n_frames
    live = [d for d in out if not d.safe]
    assert live and all(d.subtask in profile.subtasks(d.adl) for d in live)
    assert [d.actuation for d in out] != [d.actuation for d in base]
    # the accelerometer's ADL evidence is a posterior over the recognizer's ADLs
    p = layers.acc_adl_proba(trial.acc[:100])
    assert p.shape == (len(layers.adls),) and abs(p.sum() - 1.0) < 1e-9


def test_adapt_recalibrates_in_place_and_refuses_bad_sessions(profile, dataset):
    ctrl = SharedController(profile, dim=DIM, n_kernels=N_KERNELS, random_state=0).fit(
        dataset.select(trials=[0, 1]))
    new = dataset.select(trials=[2], adl="open_jar")
    with pytest.raises(DataFormatError):
        ctrl.adapt(Dataset([]))
    t = new.trials[0]
    fewer = Trial(t.subject, t.adl, t.trial, t.emg[:, :-5], t.acc, t.subtask, t.segment,
                  t.force_state, t.last_rep, frame_rate_hz=t.frame_rate_hz)
    with pytest.raises(DataFormatError, match="channels"):
        ctrl.adapt(Dataset([fewer]))
    before = copy.deepcopy(ctrl)
    ctrl.adapt(new)
    out = list(replay(ctrl, t))
    assert len(out) == t.n_frames and any(not d.safe for d in out)
    ref = list(replay(before, t))
    assert [d.adl_confidence for d in out] != [d.adl_confidence for d in ref]


class _WholeWindows:
    """The fitted layers with whole-window transforms for streams: every query transforms
    its window anew."""

    def __init__(self, layers):
        self._layers = layers

    def subtask_stream(self, adl, query_every):
        return WindowStream(lambda w: self._layers.subtask_proba(adl, w),
                            self._layers.subtask_window_frames)

    def recent_subtask_stream(self, adl, query_every):
        if self._layers.recent_subtask_stream(adl, query_every) is None:
            return None
        return WindowStream(lambda w: self._layers.recent_subtask_proba(adl, w),
                            self._layers.recent_window_frames)

    def acc_adl_stream(self, query_every):
        if self._layers.acc_adl_model is None:
            return None
        return WindowStream(self._layers.acc_adl_proba,
                            self._layers.adl_recognizer.window_frames)

    def __getattr__(self, name):
        return getattr(self._layers, name)


def test_streams_decide_exactly_as_whole_window_transforms(profile, fitted, dataset):
    # Two ADLs back to back in one stream (no reset between), so the ADL changes mid-stream
    # and the new ADL's sub-task stream is refilled from the ring buffer.
    trials = [dataset.select(trials=[2], adl=a).trials[0] for a in ADLS[:2]]
    fields = ("actuation", "adl", "adl_confidence", "subtask", "subtask_confidence", "reason")

    emg = np.concatenate([t.emg for t in trials])
    acc = np.concatenate([t.acc for t in trials])
    force = np.concatenate([t.force_state for t in trials]).astype(str)

    def run(ctrl):
        session = ctrl.session()
        steps = (session.step(emg[i], acc[i], force[i], timestamp_s=0.05 * i)
                 for i in range(len(emg)))
        return [tuple(getattr(d, f) for f in fields) for d in steps]


    # Every recognition may switch the ADL, so the second trial's ADL is taken up.
    kw = dict(dim=DIM, random_state=0, adl_tracker=ADLHysteresis(n=1))
    slow = SharedController.from_layers(profile, _WholeWindows(fitted.layers_), **kw)
    fast = SharedController.from_layers(profile, fitted.layers_, **kw)
    out = run(fast)
    assert len({d[1] for d in out if d[1] is not None}) == 2  # both ADLs were followed
    assert out == run(slow)


def test_letgo_subtasks_of_the_fitted_layers_are_the_releases_of_a_held_object(profile, fitted):
    opening = frozenset(opening_actuations(profile))
    got = {}
    for adl in ADLS:
        labels = profile.subtasks(adl)
        view = AdlView.from_layers(fitted.layers_, adl, labels, profile, opening)
        got[adl] = [s for s, g in zip(labels, view.letgo, strict=True) if g]
        # Without the profile's openings the view has no let-go mask (and own_grip does
        # nothing).
        assert AdlView.from_layers(fitted.layers_, adl, labels).letgo is None
    # The reaches open whatever the force but follow no hold; realign lets go of the cap to
    # turn it again.
    assert got == {"open_jar": ["release_jar", "realign", "release_cap"],
                   "drink_from_cup": ["release_cup"]}


def _switch_frame(fitted, profile, first, then, **watch) -> int | None:
    """Frames of ``then`` (streamed after ``first`` without a reset) until the ADL is right
    for the rest of it."""
    ctrl = SharedController.from_layers(profile, fitted.layers_, dim=DIM,
                                        adl_tracker=ADLFilter(**watch))
    session = ctrl.session()
    list(replay(session, first))
    t0 = first.n_frames / first.frame_rate_hz
    ok = [session.step(then.emg[i], then.acc[i], str(then.force_state[i]),
                       timestamp_s=t0 + i / then.frame_rate_hz).adl == then.adl
          for i in range(then.n_frames)]
    return next((f for f in range(len(ok)) if all(ok[f:])), None)


def test_change_watch_follows_the_next_adl_sooner_without_a_reset(profile, fitted, dataset):
    jar = dataset.select(trials=[2], adl="open_jar").trials[0]
    cup = dataset.select(trials=[2], adl="drink_from_cup").trials[0]
    for first, then in ((jar, cup), (cup, jar)):
        plain = _switch_frame(fitted, profile, first, then, change_frames=None)
        watched = _switch_frame(fitted, profile, first, then)  # the default watch
        assert plain is not None and watched is not None
        # The whole window needs most of its 100 frames to turn; the watch restarts it once
        # the last 30 frames are the new ADL's.
        assert watched <= plain - 10, (first.adl, then.adl, plain, watched)


def test_sessions_on_one_controller_do_not_disturb_each_other(fitted, dataset):
    # Two sessions fed different trials frame by frame in alternation decide as each alone.
    a = dataset.select(trials=[2], adl="open_jar").trials[0]
    b = dataset.select(trials=[1], adl="drink_from_cup").trials[0]
    alone = [[d.to_dict() for d in replay(fitted, t)] for t in (a, b)]
    sa, sb = fitted.session(), fitted.session()
    both: list[list[dict]] = [[], []]
    for i in range(max(a.n_frames, b.n_frames)):
        for k, (s, t) in enumerate(((sa, a), (sb, b))):
            if i < t.n_frames:
                both[k].append(s.step(t.emg[i], t.acc[i], str(t.force_state[i]),
                                      timestamp_s=i * (1.0 / t.frame_rate_hz)).to_dict())
    assert both == alone
    assert {d["adl"] for d in both[0][200:]} != {d["adl"] for d in both[1][200:]}


def test_a_session_of_an_earlier_fit_refuses_to_step(fitted, dataset):
    ctrl = copy.deepcopy(fitted)
    trial = dataset.select(trials=[2], adl="open_jar").trials[0]
    old = ctrl.session()
    old.step(trial.emg[0], trial.acc[0], "no_contact")
    ctrl.adapt(dataset.select(trials=[0]))
    with pytest.raises(RuntimeError, match="start a new one"):
        old.step(trial.emg[1], trial.acc[1], "no_contact")
    assert ctrl.session().step(trial.emg[0], trial.acc[0], "no_contact").frame == 0


def test_implausible_training_frames_are_held_for_every_layer(profile, dataset):
    # One sample of 1e300 in the EMG and one in the acc of a training trial: before, MiniRocket
    # refused the whole fit ("missing values", after RuntimeWarnings) and the EMG encoder's
    # channel range stretched to 1e300. Now the frames are held, as a live session holds them.
    import warnings


    ts = list(dataset.select(trials=[0]).trials)
    t = ts[0]
    emg, acc = np.array(t.emg), np.array(t.acc)
    emg[7, 3], acc[11, 1] = 1e300, -1e300
    ts[0] = Trial(t.subject, t.adl, t.trial, emg, acc, t.subtask, t.segment, t.force_state,
                  t.last_rep, t.frame_rate_hz)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("error", RuntimeWarning)
        ctrl = SharedController(profile, dim=DIM, n_kernels=N_KERNELS, random_state=0).fit(
            Dataset(ts, profile=profile))
    held = [str(w.message) for w in caught if "last plausible frame" in str(w.message)]
    assert len(held) == 1 and f"trial {t.id}:" in held[0] and "frame 7, 11" in held[0]
    assert ctrl.layers_.adl_recognizer.classifier_.channel_high_.max() < 10.0
    trial = dataset.select(trials=[2], adl="open_jar").trials[0]
    assert sum(not d.safe for d in replay(ctrl, trial)) > 0

    ts[0] = Trial(t.subject, t.adl, t.trial, np.full_like(emg, 50.0), acc, t.subtask,
                  t.segment, t.force_state, t.last_rep, t.frame_rate_hz)
    with pytest.raises(DataFormatError, match=f"trial {t.id}: no plausible frame"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            SharedController(profile, dim=DIM, n_kernels=N_KERNELS).fit(
                Dataset(ts, profile=profile))


def test_acc_features_fix_every_accelerometer_classifier_and_survive_a_save(tmp_path, profile,
                                                                            dataset):
    train = dataset.select(trials=[0, 1])
    ctrl = SharedController(profile, dim=DIM, n_kernels=N_KERNELS, acc_features=("jerk",),
                            random_state=0).fit(train)
    layers = ctrl.layers_
    models = [m for a in ADLS for m in (layers.per_adl[a].subtask, layers.per_adl[a].recent)]
    assert layers.acc_adl_model is not None
    assert {m.features for m in [*models, layers.acc_adl_model]} == {("jerk",)}
    ctrl.save(tmp_path / "m")
    loaded = SharedController.load(tmp_path / "m")
    assert loaded.acc_features == ["jerk"] or loaded.acc_features == ("jerk",)
    assert loaded.layer_params()["acc_features"] == ("jerk",)
    trial = dataset.select(trials=[2], adl="open_jar").trials[0]
    assert [d.actuation for d in replay(loaded, trial)] == [d.actuation
                                                             for d in replay(ctrl, trial)]


def test_electrodes_select_the_channels_of_fit_adapt_and_replay(profile, dataset, tmp_path):
    n = dataset.trials[0].emg.shape[1]
    ctrl = SharedController(profile, dim=DIM, n_kernels=N_KERNELS, electrodes=range(0, n, 5),
                            random_state=0)
    assert ctrl.select_electrodes(dataset).trials[0].emg.shape[1] == len(range(0, n, 5))
    ctrl.fit(dataset.select(trials=[0, 1]))
    assert ctrl.n_emg_channels_ == len(range(0, n, 5))
    few = dataset.select_channels(range(0, n, 5))
    assert ctrl.select_electrodes(few) is few  # a recording of those electrodes alone
    trial = ctrl.select_electrodes(dataset.select(trials=[2], adl="open_jar")).trials[0]
    np.testing.assert_array_equal(trial.emg,
                                  few.select(trials=[2], adl="open_jar").trials[0].emg)
    assert any(not d.safe for d in replay(ctrl, trial))
    ctrl.adapt(dataset.select(trials=[2]))  # the full recording: its electrodes are kept
    ctrl.save(tmp_path / "m")  # a range is saved as its list
    assert SharedController.load(tmp_path / "m").electrodes == list(range(0, n, 5))
    meta, arrays = state.load_state(tmp_path / "m", kind="SharedController")
    meta["params"]["electrodes"] = [0, 1]  # fewer than the layers read
    state.save_state(tmp_path / "bad", meta, arrays, kind="SharedController")
    with pytest.raises(ModelFormatError, match="electrodes names 2 EMG channels"):
        SharedController.load(tmp_path / "bad")
    with pytest.raises(ValueError, match="has 30 EMG channels, channel 30 does not exist"):
        ctrl.select_electrodes(dataset.select_channels(range(30)))


def test_replay_goes_on_after_the_sessions_last_timestamp(fitted, dataset):
    a, b = dataset.select(trials=[2]).trials[:2]
    session = fitted.session()
    first = list(replay(session, a))
    second = list(replay(session, b, reset=False))
    assert second[0].timestamp_s == pytest.approx(first[-1].timestamp_s + 1 / a.frame_rate_hz)
    assert not any("stale_frame" in d.reasons or "missing_frames" in d.reasons for d in second)
    assert second[0].frame == first[-1].frame + 1  # the same stream, no restart
    again = list(replay(session, b))  # reset: the clock starts over
    assert again[0].timestamp_s == 0.0 and again[0].frame == 0
