"""MiniRocket features are exact and the linear scores within 1e-4 relative, same labels."""

from __future__ import annotations

import numpy as np


def _model(layers, name):
    if name == "acc_adl":
        return layers.acc_adl_model
    kind, adl = name.split("/")
    m = layers.per_adl[adl]
    return m.subtask if kind == "subtask" else m.recent


def test_features_scores_and_labels(tiny_controller, host_lib, held_out):
    layers = tiny_controller.layers_
    worst = 0.0
    for mi, info in enumerate(host_lib.manifest["rockets"]):
        model = _model(layers, info["name"])
        w = info["window"]
        for trial in held_out:
            acc = trial.acc
            wins = np.stack([acc[e - w: e].T for e in range(w, acc.shape[0] + 1, 11)])
            feats, scores, proba = model.transform(wins), model.decision(wins), \
                model.predict_proba(wins)
            for i in range(wins.shape[0]):
                f, s, p = host_lib.rocket_window(mi, wins[i])
                np.testing.assert_array_equal(f, feats[i], err_msg=info["name"])
                ref = scores[i]
                err = np.abs(s[: ref.size] - ref).max() / np.abs(ref).max()
                worst = max(worst, err)
                assert err <= 1e-4, (info["name"], i, err)
                assert int(np.argmax(p)) == int(np.argmax(proba[i])), info["name"]
                np.testing.assert_allclose(p, proba[i], atol=1e-5)
    assert worst > 0.0  # a real comparison of two computations


def test_ring_window_equals_explicit_window(tiny_controller, host_lib, held_out):
    acc = held_out[0].acc
    host_lib.reset()
    for f in acc[:137]:
        assert host_lib.acc_push(f) == 0
    for mi, info in enumerate(host_lib.manifest["rockets"]):
        w = info["window"]
        f_ring, s_ring, _ = host_lib.rocket(mi)
        f_win, s_win, _ = host_lib.rocket_window(mi, acc[137 - w: 137].T)
        np.testing.assert_array_equal(f_ring, f_win)
        np.testing.assert_array_equal(s_ring, s_win)


def test_double_posterior_matches_python(tiny_controller, host_lib, held_out):
    """``sc_rocket_proba`` (what the trackers read): float64 posteriors from the fixed-point
    scores, within 1e-5 of ``predict_proba``."""
    layers = tiny_controller.layers_
    acc = held_out[1].acc
    host_lib.reset()
    for f in acc[:180]:
        host_lib.acc_push(f)
    for mi, info in enumerate(host_lib.manifest["rockets"]):
        w = info["window"]
        want = _model(layers, info["name"]).predict_proba(acc[180 - w: 180].T[None])[0]
        got = host_lib.rocket_proba(mi)
        assert got.dtype == np.float64
        np.testing.assert_allclose(got, want, atol=1e-5)
        assert int(np.argmax(got)) == int(np.argmax(want))


def _stream_checks(lib, emg, acc, force):
    """Step ``sc_step`` over the frames and compare, after every frame, each stream's
    incremental features with the whole-window transform of the same newest frames; returns
    (windows compared, frames recounted)."""
    names = [r["name"] for r in lib.manifest["rockets"]]
    adls = lib.manifest["adls"]
    n_cmp = n_dirty = 0
    lib.reset()
    for t in range(emg.shape[0]):
        _, d = lib.step(emg[t], acc[t], force[t])
        models = [("acc_adl", 2)]
        if d.adl >= 0:
            models += [(f"subtask/{adls[d.adl]}", 0), (f"recent/{adls[d.adl]}", 1)]
        for name, slot in models:
            if name not in names:
                continue
            mi = names.index(name)
            info = lib.manifest["rockets"][mi]
            got, r = lib.stream_features(slot, info["n_features"])
            if got is None:
                continue
            want = lib.rocket(mi)[0]
            np.testing.assert_array_equal(got, want, err_msg=f"{name} frame {t}")
            n_cmp += 1
            n_dirty += r
    return n_cmp, n_dirty


def test_classifications_take_the_left_ends_counted_ahead(host_lib, held_out):
    """On the classification frames the sub-task stream's query takes its window's left
    ends from the counts made two frames before (every dilation short enough), and its
    features are still the whole-window ones; a frame without such counts (the first
    query of a window) counts them itself."""
    from shared_control.data import FORCE_STATES

    trial = held_out[0]
    force = [FORCE_STATES.index(s) for s in trial.force_state]
    names = [r["name"] for r in host_lib.manifest["rockets"]]
    adls = host_lib.manifest["adls"]
    ahead = queried = 0
    host_lib.reset()
    for t in range(300):
        _, d = host_lib.step(trial.emg[t], trial.acc[t], force[t])
        if not d.work & 4:
            continue
        mi = names.index(f"subtask/{adls[d.adl]}")
        info = host_lib.manifest["rockets"][mi]
        got, _ = host_lib.stream_features(0, info["n_features"])
        np.testing.assert_array_equal(got, host_lib.rocket(mi)[0], err_msg=f"frame {t}")
        queried += 1
        ahead += host_lib.stream_edges(0) != 0
    assert queried > 50
    assert ahead >= queried - 3  # all but the first query after a (re)start
    assert host_lib.stream_edges(2) == 0


def test_incremental_features_are_the_whole_window_ones(host_lib, held_out):
    from shared_control.data import FORCE_STATES

    trial = held_out[0]
    force = [FORCE_STATES.index(s) for s in trial.force_state]
    n_cmp, _ = _stream_checks(host_lib, trial.emg[:400], trial.acc[:400], force[:400])
    assert n_cmp > 600


def test_incremental_features_recount_differing_moving_stds(tiny_controller, host_lib,
                                                            held_out):
    """An axis near 7.9 g with micro-g motion: the window's moving std (running sums from
    the window's start) differs from the stream's, so the recount is exercised; the
    features stay the whole-window ones."""
    from shared_control.data import FORCE_STATES

    per_adl = tiny_controller.layers_.per_adl
    trial = next(t for t in held_out if "mstd" in per_adl[t.adl].subtask.features)
    rng = np.random.default_rng(3)
    acc = np.array(trial.acc[:260], dtype=np.float64)
    acc[:, 0] = 7.9 + 1e-6 * rng.standard_normal(acc.shape[0])
    force = [FORCE_STATES.index(s) for s in trial.force_state[:260]]
    n_cmp, n_dirty = _stream_checks(host_lib, trial.emg[:260], acc, force)
    assert n_cmp > 300 and n_dirty > 0


def test_incremental_features_with_a_jerk_channel(tiny_controller, tiny_twin, held_out,
                                                  tmp_path):
    """A sub-task classifier on raw + jerk (no moving std): the window's own jerk of its
    first frame (0) against the stream's; the features stay the whole-window ones."""
    import copy
    import shutil

    import pytest

    from shared_control.data import FORCE_STATES
    from shared_control.device import HostLibrary, export_controller
    from shared_control.recognition import SubtaskClassifier

    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler (cc) on PATH")
    ctl = copy.deepcopy(tiny_controller)
    models = ctl.layers_.per_adl
    adl = next(a for a in models if models[a].subtask.features == ("raw",))
    old = models[adl].subtask
    w = 100
    acc = np.concatenate([t.acc for t in tiny_twin.select(trials=[0, 1]).trials if t.adl == adl])
    wins = np.stack([acc[e - w: e].T for e in range(w, acc.shape[0] + 1, 7)])
    labels = list(old.labels)
    y = np.array([labels[i] for i in np.argmax(old.predict_proba(wins), axis=1)])
    models[adl].subtask = SubtaskClassifier(features=("raw", "jerk"), n_kernels=168,
                                            random_state=0).fit(wins, y).compile(labels)
    export_controller(ctl, tmp_path / "c")
    lib = HostLibrary(tmp_path / "c", tmp_path / "host")
    info = next(r for r in lib.manifest["rockets"] if r["name"] == f"subtask/{adl}")
    assert info["window"] == w
    trial = next(t for t in held_out if t.adl == adl)
    force = [FORCE_STATES.index(s) for s in trial.force_state[:300]]
    n_cmp, _ = _stream_checks(lib, trial.emg[:300], trial.acc[:300], force)
    assert n_cmp > 300


def test_a_new_adls_refill_is_counted_before_its_first_query(host_lib, held_out):
    """A new ADL's two streams are refilled on the frames before their first query, not all
    on the frame of the change: after a change whose first query is more than three frames
    away work is left pending, it is done by that query, and every query of the stream
    (the held-out trials back to back: a change mid-stream) gives the whole-window
    features."""
    from shared_control.data import FORCE_STATES

    emg = np.concatenate([t.emg for t in held_out])
    acc = np.concatenate([t.acc for t in held_out])
    force = [FORCE_STATES.index(s) for t in held_out for s in t.force_state]
    names = [r["name"] for r in host_lib.manifest["rockets"]]
    adls = host_lib.manifest["adls"]
    host_lib.reset()
    prev, deferred, changes, queried = -1, 0, 0, 0
    for t in range(emg.shape[0]):
        _, d = host_lib.step(emg[t], acc[t], force[t])
        pending = host_lib.stream_pending(0) + host_lib.stream_pending(1)
        if d.adl >= 0 and d.adl != prev:
            changes += 1
            deferred += pending > 0
        prev = d.adl
        if not d.work & 4:
            continue
        assert pending == 0, f"frame {t}: the query left {pending} units of its refill"
        for kind, slot in (("subtask", 0), ("recent", 1)):
            name = f"{kind}/{adls[d.adl]}"
            if name not in names:
                continue
            mi = names.index(name)
            n_features = host_lib.manifest["rockets"][mi]["n_features"]
            got, _ = host_lib.stream_features(slot, n_features)
            np.testing.assert_array_equal(got, host_lib.rocket(mi)[0], err_msg=f"frame {t}")
        queried += 1
    assert changes >= 2 and deferred >= 1 and queried > 50
