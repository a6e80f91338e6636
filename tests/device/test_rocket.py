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


def _reference_steps(ctl, trial, force):
    """What sc_step decides, from the Python layers' public pieces: the session's schedule
    (control/_schedule.py) restated, the ADL of the latest recognition, the arg max of the
    latest sub-task classification and the recall of the two."""
    layers = ctl.layers_
    rec = layers.adl_recognizer
    w, every, adl_every = ctl.window_frames, ctl.subtask_every_frames, ctl.adl_every_frames
    enc = rec.classifier_.streaming_encoder(w)
    min_emg = rec.stream(w).min_frames
    warmup = max(w if ctl.warmup_frames is None else ctl.warmup_frames, min_emg)
    sub_w = min(layers.subtask_window_frames, w)
    adl = sub = None
    out = []
    for t in range(trial.n_frames):
        enc.push(trial.emg[t])
        n = t + 1
        if n < warmup:
            out.append((-3, -1, -1, -1))
            continue
        adl_frame = (n - warmup) % every == 0 if n < w else (n - w) % adl_every == 0
        if adl_frame and n >= min_emg:
            adl = int(np.argmax(rec.proba_encoded(enc.partial_vector()[None])[0]))
        elif n >= w and adl is not None and (n - w) % every == every // 2:
            model = layers.per_adl[layers.adls[adl]].subtask
            sub = int(np.argmax(model.predict_proba(trial.acc[n - sub_w: n].T[None])[0]))
        act = -1
        if adl is not None and sub is not None:
            name = layers.adls[adl]
            a, _ = layers.recall(name, ctl.profile.subtasks(name)[sub], force[t])
            act = list(layers.recall_model.actuations_).index(a)
        out.append((0, -1 if adl is None else adl, -1 if sub is None else sub, act))
    return np.array(out)


def test_step_follows_the_schedule_and_decides_as_python(tiny_controller, host_lib,
                                                          held_out):
    from shared_control.data import FORCE_STATES

    n_sub = 0
    for trial in held_out:
        force = list(trial.force_state)
        want = _reference_steps(tiny_controller, trial, force)
        host_lib.reset()
        got = np.array([(r, d[0], d[2], d[3]) for r, d in (
            host_lib.step(trial.emg[t], trial.acc[t], FORCE_STATES.index(force[t]))
            for t in range(trial.n_frames))])
        np.testing.assert_array_equal(got, want, err_msg=trial.id)
        n_sub += int((got[:, 2] >= 0).sum())
    assert n_sub > 1000
