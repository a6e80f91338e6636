"""The error-correction maths: scaled likelihoods, forward filter, indicator node, loop hazard."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shared_control.control._filter import (
    PROB_FLOOR,
    HabitContext,
    LoopHazard,
    _normalise,
    filter_sequence,
    indicator_posterior,
    mixed_transition,
    scaled_likelihood,
)


# ------------------------------------------------------------------ the reference filter
class ForwardFilter:
    """The plain first-order forward filter over segments: the reference that
    :func:`filter_sequence` must equal where it has no loops (written out here, the product
    has only ``filter_sequence``).

    Parameters
    ----------
    initial : (n_states,) array_like
        Distribution of the first segment of a trial.
    """

    def __init__(self, initial) -> None:
        self.initial = _normalise(np.clip(np.asarray(initial, dtype=np.float64), 0.0, None))
        self.belief = self.initial.copy()

    def reset(self) -> None:
        """Start a new trial: the current segment is the first one."""
        self.belief = self.initial.copy()

    def update(self, likelihood) -> np.ndarray:
        """Fold the evidence (scaled likelihood) of the current segment into the belief."""
        lik = np.asarray(likelihood, dtype=np.float64)
        self.belief = _normalise(np.clip(lik, PROB_FLOOR, None) * self.belief)
        return self.belief

    def predict(self, transition) -> np.ndarray:
        """Move to the next segment: belief becomes ``T.T @ belief`` and is returned."""
        t = np.asarray(transition, dtype=np.float64)
        self.belief = _normalise(self.belief @ t)
        return self.belief


def filter_predictions(posteriors, transitions, initial, class_prior,
                       weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Offline forward filter over one trial's segments.

    Parameters
    ----------
    posteriors : (n_segments - 1, n_states) array_like
        Classifier posterior of the window of each segment ``t-1`` used to predict ``t``.
    transitions : (n_segments - 1, n_states, n_states) array_like
        Transition matrix used to go from segment ``t-1`` to ``t`` (chosen by the indicator of
        segment ``t-1``).
    initial : (n_states,) array_like
        Distribution of the first segment.
    class_prior : (n_states,) array_like
        Classifier training class prior.
    weight : float
        Evidence weight, see :func:`scaled_likelihood`.

    Returns
    -------
    predicted : (n_segments - 1,) int
        ``argmax prior_t`` for ``t = 1 .. n_segments - 1``.
    corrected_previous : (n_segments - 1,) int
        ``argmax belief_{t-1}``, the corrected recognition of segment ``t-1``.
    """
    posteriors = np.asarray(posteriors, dtype=np.float64)
    transitions = np.asarray(transitions, dtype=np.float64)
    f = ForwardFilter(initial)
    n = posteriors.shape[0]
    predicted = np.empty(n, dtype=np.intp)
    corrected = np.empty(n, dtype=np.intp)
    for t in range(n):
        belief = f.update(scaled_likelihood(posteriors[t], class_prior, weight))
        corrected[t] = int(np.argmax(belief))
        predicted[t] = int(np.argmax(f.predict(transitions[t])))
    return predicted, corrected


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


def test_indicator_weight_tempers_an_overconfident_indicator():
    plain = indicator_posterior([0.99, 0.01], [0.25, 0.25])
    soft = indicator_posterior([0.99, 0.01], [0.25, 0.25], weight=0.25)
    assert plain[0] > soft[0] > 0.25 > soft[1] > plain[1]
    # the ratio is raised to the weight: (99 ** 0.25) * (1 / 3) odds
    assert soft[0] / (1 - soft[0]) == pytest.approx(99 ** 0.25 / 3, rel=1e-3)
    assert indicator_posterior([0.99], [0.0], weight=0.25)[0] == 0.0


def test_filter_sequence_without_loops_is_the_plain_forward_filter():
    rng = np.random.default_rng(0)
    post = rng.dirichlet(np.ones(3), size=6)
    ind = rng.random((6, 3))
    prior = np.array([0.1, 0.4, 0.2])
    t1 = np.roll(np.eye(3), 2, axis=1) * 0.8 + 0.2 / 3
    got = filter_sequence(post, T, t1, ind, prior, [0.6, 0.3, 0.1], [0.5, 0.3, 0.2], 0.7,
                          indicator_weight=0.5)
    trans = np.stack([mixed_transition(T, t1, indicator_posterior(ind[t], prior, 0.5))
                      for t in range(6)])
    want, _ = filter_predictions(post, trans, [0.6, 0.3, 0.1], [0.5, 0.3, 0.2], 0.7)
    np.testing.assert_array_equal(got, want)


def test_habit_context_resolves_a_personal_swap():
    labels = ["a", "b", "c", "d"]
    # the user does b, c the other way round in half the trials
    seqs = [list("abcd"), list("acbd"), list("abcd"), list("acbd")]
    ctx = HabitContext(labels, seqs, kappa=1.0)
    dbn = np.full((4, 4), 0.05)
    dbn[0, 1] = dbn[1, 2] = dbn[2, 3] = dbn[3, 3] = 0.85  # habitual order a b c d
    joint = np.zeros((5, 4))
    joint[0, 2] = 1.0  # a then c (the swap): b comes next
    assert int(np.argmax(ctx.predict(joint, dbn).sum(axis=0))) == 1
    joint[:] = 0.0
    joint[1, 2] = 1.0  # b then c: d comes next
    assert int(np.argmax(ctx.predict(joint, dbn).sum(axis=0))) == 3
    joint[:] = 0.0
    joint[3, 2] = 1.0  # never seen (d then c): the DBN's row
    np.testing.assert_allclose(ctx.predict(joint, dbn).sum(axis=0), dbn[2])
    # sequence-level: the swap trial a c b d
    post = np.eye(4)[[0, 2, 1]] * 0.9 + 0.025
    ind = np.zeros((3, 4))
    prior = np.zeros(4)
    first = filter_sequence(post, dbn, dbn, ind, prior, [1, 0, 0, 0], [0.25] * 4, 1.0)
    second = filter_sequence(post, dbn, dbn, ind, prior, [1, 0, 0, 0], [0.25] * 4, 1.0,
                             context=ctx)
    # after a: b and c are equally common, the DBN's habitual b wins; after a, c: b (the swap)
    assert second.tolist() == [1, 1, 3]
    assert first.tolist() == [1, 3, 2]  # the first-order DBN expects d after c
    with pytest.raises(ValueError, match="kappa"):
        HabitContext(labels, seqs, kappa=0.0)


