"""The real layers behind the controller, end to end on a tiny synthetic dataset.

1 subject, 2 ADLs, 3 trials, D = 1024, 168 MiniRocket kernels: small enough for seconds, big
enough that the whole chain (HDC EMG encoder, MiniRocket, DBN, recall) runs for real.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from shared_control.control import SharedController, replay
from shared_control.errors import DataFormatError, ModelFormatError

ADLS = ["open_jar", "drink_from_cup"]
DIM = 1024
N_KERNELS = 168


@pytest.fixture(scope="module")
def profile():
    from shared_control.data import default_profile

    return default_profile()


@pytest.fixture(scope="module")
def dataset(profile):
    from shared_control.data.synthetic import generate

    return generate(profile, n_subjects=1, n_trials=3, seed=0, adls=ADLS)


@pytest.fixture(scope="module")
def fitted(profile, dataset):
    train = dataset.select(trials=[0, 1])
    return SharedController(profile, dim=DIM, n_kernels=N_KERNELS, random_state=0).fit(train)


@pytest.fixture(scope="module")
def decisions(fitted, dataset):
    trial = dataset.select(trials=[2], adl="open_jar").trials[0]
    return trial, list(replay(fitted, trial))


def test_replay_gives_one_valid_decision_per_frame(profile, fitted, decisions):
    trial, out = decisions
    assert len(out) == trial.n_frames
    assert [d.frame for d in out] == list(range(trial.n_frames))
    assert all(d.actuation in profile.actuations for d in out)
    assert all(d.safe and d.reason == "warming_up" for d in out[:19])
    # after the 1 s warm-up the ADL recognizer answers on the partial EMG window, and the
    # sub-task is the DBN's first one until the classifier has a full window
    assert all(d.adl in ADLS and d.subtask is not None for d in out[19:100])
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
    names = sorted(p.name for p in (tmp_path / "ctrl").iterdir())
    assert names == ["arrays.npz", "controller.json", "manifest.json"]
    loaded = SharedController.load(tmp_path / "ctrl")
    again = list(replay(loaded, trial))
    assert [d.to_dict() for d in again] == [d.to_dict() for d in out]
    state = json.loads((tmp_path / "ctrl" / "controller.json").read_text())
    assert state["profile"]["name"] == "paper" and state["params"]["dim"] == DIM


def _saved(tmp_path, fitted, name="c"):
    d = tmp_path / name
    fitted.save(d)
    return d


def test_tampered_or_truncated_directory_is_a_model_format_error(tmp_path, fitted):
    d = _saved(tmp_path, fitted, "tamper")
    doc = json.loads((d / "controller.json").read_text())
    doc["params"]["hysteresis"] = 5
    (d / "controller.json").write_text(json.dumps(doc))
    with pytest.raises(ModelFormatError, match=r"controller\.json"):
        SharedController.load(d)

    d = _saved(tmp_path, fitted, "trunc")
    data = (d / "arrays.npz").read_bytes()
    (d / "arrays.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFormatError, match=r"arrays\.npz.*truncated"):
        SharedController.load(d)

    d = _saved(tmp_path, fitted, "flip")
    data = bytearray((d / "arrays.npz").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (d / "arrays.npz").write_bytes(bytes(data))
    with pytest.raises(ModelFormatError, match="sha256"):
        SharedController.load(d)

    d = _saved(tmp_path, fitted, "nomanifest")
    (d / "manifest.json").unlink()
    with pytest.raises(ModelFormatError, match="manifest"):
        SharedController.load(d)
    with pytest.raises(ModelFormatError, match="not a directory"):
        SharedController.load(tmp_path / "does-not-exist")


def test_consistent_but_malformed_content_is_a_model_format_error(tmp_path, fitted):
    # Rewrite the arrays with a wrong shape and a matching manifest: the content checks fire.
    from shared_control.control._persist import read_dir, write_dir

    d = _saved(tmp_path, fitted, "shape")
    state, arrays = read_dir(d)
    arrays["adl/channel_low"] = arrays["adl/channel_low"][:-1]
    write_dir(d, {k: v for k, v in state.items() if k not in ("format", "version")}, arrays)
    with pytest.raises(ModelFormatError):
        SharedController.load(d)


def test_fit_rejects_trials_outside_the_profile(profile, dataset):
    from shared_control.data import Profile

    d = profile.to_dict()
    d["adl"] = [a for a in d["adl"] if a["name"] != "drink_from_cup"]
    small = Profile.from_dict(d)
    with pytest.raises(DataFormatError, match="drink_from_cup"):
        SharedController(small, dim=DIM, n_kernels=N_KERNELS).fit(dataset)


@pytest.mark.parametrize("kind", ["ridge", "logistic"])
def test_fast_subtask_path_equals_subtask_classifier(profile, dataset, kind):
    from shared_control.control._adapters import FastSubtask, segment_windows
    from shared_control.recognition import SubtaskClassifier

    trials = dataset.select(adl="open_jar").trials
    X = np.concatenate([segment_windows(t)[0] for t in trials[:2]])
    y = np.concatenate([[s.label for s in t.segments()] for t in trials[:2]])
    clf = SubtaskClassifier(n_kernels=N_KERNELS, classifier=kind, random_state=0).fit(X, y)
    fast = FastSubtask.from_classifier(clf, profile.subtasks("open_jar"))
    assert fast.kind == clf.classifier
    Xt = segment_windows(trials[2])[0]
    cols = [profile.subtasks("open_jar").index(c) for c in clf.classes_]
    np.testing.assert_allclose(fast.proba(Xt)[:, cols], clf.predict_proba(Xt), atol=1e-9)


def test_indicator_states_match_the_recognizer(fitted, dataset, profile):
    from shared_control.control._adapters import indicator_states, segment_windows

    rec = fitted.layers_.adl
    t = dataset.select(trials=[2], adl="open_jar").trials[0]
    _, emg, segs = segment_windows(t)
    labels = profile.subtasks("open_jar")
    for i in (3, len(segs) // 2, len(segs) - 2):
        got = indicator_states(rec, emg[i], "open_jar", labels)
        want = [rec.predict_last_rep_proba(emg[i], adl="open_jar", subtask=s) for s in labels]
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_integration_experiment_runs_and_plots(tmp_path, profile, dataset):
    from shared_control.experiments import integration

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
    from shared_control.control._adapters import current_windows

    trial = dataset.trials[0]
    acc, labels = current_windows(trial, 100, 20)
    stops = list(range(100, trial.n_frames + 1, 20))
    assert acc.shape == (len(stops), 3, 100)
    assert labels == [str(trial.subtask[f - 1]) for f in stops]
    np.testing.assert_array_equal(acc[1], trial.acc[20:120].T)
