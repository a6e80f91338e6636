"""The error-correction maths: scaled likelihoods, forward filter, indicator node, loop hazard."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shared_control.control import (
    ForwardFilter,
    LoopHazard,
    filter_predictions,
    filter_sequence,
    indicator_posterior,
    mixed_transition,
    scaled_likelihood,
)

# A 3-state chain 0 -> 1 -> 2 -> 0, almost deterministic.
T = np.array([[0.05, 0.9, 0.05], [0.05, 0.05, 0.9], [0.9, 0.05, 0.05]])


def test_scaled_likelihood_divides_by_the_class_prior():
    lik = scaled_likelihood([0.5, 0.25, 0.25], [0.5, 0.25, 0.25])
    np.testing.assert_allclose(lik, [1 / 3] * 3)
    tempered = scaled_likelihood([0.9, 0.05, 0.05], [1 / 3] * 3, weight=0.5)
    assert tempered[0] < scaled_likelihood([0.9, 0.05, 0.05], [1 / 3] * 3)[0]
    assert np.isclose(tempered.sum(), 1.0)


def test_forward_filter_predict_and_update():
    f = ForwardFilter([1.0, 0.0, 0.0])
    np.testing.assert_allclose(f.predict(T), T[0])
    b = f.update([0.1, 0.1, 0.8])
    assert np.argmax(b) == 1  # the prior (0.9 on state 1) outweighs an 8:1 likelihood
    f.reset()
    np.testing.assert_allclose(f.belief, [1.0, 0.0, 0.0])


def test_filter_corrects_a_classifier_error_that_the_dbn_contradicts():
    # truth 0, 1, 2, 0; the classifier says 2 (confidently-ish) for segment 1
    post = np.array([[0.8, 0.1, 0.1], [0.15, 0.25, 0.6], [0.1, 0.1, 0.8]])
    trans = np.stack([T] * 3)
    pred, corrected = filter_predictions(post, trans, [0.9, 0.05, 0.05], [1 / 3] * 3)
    assert corrected.tolist() == [0, 1, 2]
    assert pred.tolist() == [1, 2, 0]
    # the paper's pipeline (argmax label into the DBN) gets segment 2 wrong
    assert [int(np.argmax(T[int(np.argmax(p))])) for p in post] == [1, 0, 0]


def test_indicator_posterior_and_mixed_transition():
    q = indicator_posterior([0.9, 0.9, 0.5], [0.5, 0.0, 0.2])
    np.testing.assert_allclose(q, [0.9, 0.0, 0.2])
    t0, t1 = np.eye(2), np.array([[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(mixed_transition(t0, t1, [0.25, 1.0]),
                               [[0.75, 0.25], [1.0, 0.0]])


def test_loop_hazard_follows_the_repeat_counts():
    loop = SimpleNamespace(first="turn", last="turn", min_repeats=2, max_repeats=4)
    hz = LoopHazard(["go", "turn", "stop"], [loop], {"turn": [3, 3, 3]}, beta=1.0)
    base = np.array([0.0, 0.3, 0.0])
    # p(n) over 2, 3, 4 is (1, 4, 1) / 6
    assert hz.prior(base, [0])[1] == 0.0  # first turn: cannot be the last
    assert hz.prior(base, [0, 1])[1] == pytest.approx(1 / 6)
    assert hz.prior(base, [0, 1, 1])[1] == pytest.approx(0.8)
    assert hz.prior(base, [0, 1, 1, 1])[1] == 1.0  # fourth turn is the last
    assert hz.prior(base, [0, 1, 1, 1, 1])[1] == 1.0
    assert hz.prior(base, [0])[0] == 0.0  # other states keep the DBN prior


def test_filter_sequence_uses_the_hazard_to_count_a_self_loop():
    # states: 0 go, 1 turn (loops on itself, exactly 3 times in training), 2 stop
    t0 = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    t1 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    loop = SimpleNamespace(first="turn", last="turn", min_repeats=2, max_repeats=4)
    hz = LoopHazard(["go", "turn", "stop"], [loop], {"turn": [3] * 20}, beta=0.01)
    truth = [0, 1, 1, 1, 2]
    post = np.full((4, 3), 0.05)
    post[np.arange(4), truth[:-1]] = 0.9
    flat = np.full((4, 3), 0.5)  # an EMG indicator that says nothing
    prior = np.array([0.0, 0.3, 0.0])
    got = filter_sequence(post, t0, t1, flat, prior, [1, 0, 0], [1 / 3] * 3, 1.0, hz)
    assert got.tolist() == truth[1:]
    without = filter_sequence(post, t0, t1, flat, prior, [1, 0, 0], [1 / 3] * 3, 1.0, None)
    assert without.tolist() != truth[1:]
