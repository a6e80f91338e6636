"""Tests of shared_control.intent.IntentModel."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from shared_control.errors import DataFormatError, ModelFormatError, UnknownLabelError
from shared_control.intent import IntentModel

from ._corpus import comb_trial, corpus


def uniform_combs(repeats: int = 5) -> tuple[list, list]:
    """comb_hair trials with 2 .. 7 strokes, each count ``repeats`` times."""
    seqs, inds = [], []
    for n in range(2, 8):
        for _ in range(repeats):
            s, i = comb_trial(n)
            seqs.append(("comb_hair", s))
            inds.append(i)
    return seqs, inds


@pytest.fixture(scope="module")
def data():
    return corpus()


@pytest.fixture(scope="module")
def model(data):
    seqs, inds = data
    return IntentModel(alpha=0.1).fit(seqs, inds)


# ---------------------------------------------------------------- fitting and smoothing


def test_fit_returns_self_and_sets_fitted_state(data):
    seqs, inds = data
    m = IntentModel()
    assert m.fit(seqs, inds) is m
    assert m.adls_ == ("open_jar", "comb_hair")
    assert list(m.classes_["open_jar"]) == ["grasp", "untwist", "realign", "place_cap", "release"]
    assert m.labels("comb_hair") == ("pick_up", "comb", "put_down")
    assert m.n_sequences_ == {"open_jar": 12, "comb_hair": 12}
    assert m.conditional_["open_jar"].shape == (2, 5, 5)


def test_additive_smoothing_values():
    seqs = [("a", ["x", "y"]), ("a", ["x", "y"]), ("a", ["x", "z"])]
    m = IntentModel(alpha=0.5, use_indicator=False).fit(seqs)
    p = m.predict_proba_next("a", "x")
    # counts from x: y 2, z 1, x 0; K = 3 labels.
    assert p["y"] == pytest.approx(2.5 / 4.5)
    assert p["z"] == pytest.approx(1.5 / 4.5)
    assert p["x"] == pytest.approx(0.5 / 4.5)  # unseen transition: small but nonzero
    m0 = IntentModel(alpha=0.0, use_indicator=False).fit(seqs)
    assert m0.predict_proba_next("a", "x")["x"] == 0.0
    big = IntentModel(alpha=100.0, use_indicator=False).fit(seqs)
    assert big.predict_proba_next("a", "x")["y"] < p["y"]


def test_vocabulary_gives_unseen_labels_probability():
    seqs = [("a", ["x", "y"])]
    m = IntentModel(alpha=0.1).fit(seqs, labels={"a": ["x", "y", "w"]})
    assert m.labels("a") == ("x", "y", "w")
    assert 0 < m.predict_proba_next("a", "x")["w"] < 0.1
    with pytest.raises(UnknownLabelError, match="segment 1"):
        IntentModel().fit([("a", ["x", "q"])], labels={"a": ["x", "y"]})


@pytest.mark.parametrize(
    ("seqs", "inds", "match"),
    [
        ([("a", [])], None, "no segments"),
        ([("a", "xy")], None, "not a string"),
        ([("a", ["x", 3])], None, "segment 1"),
        ([(None, ["x"])], None, "the ADL"),
        ([("a", ["x", "y"])], [[0]], "1 values for 2 segments"),
        ([("a", ["x", "y"])], [[0, 2]], "segment 1: expected 0 or 1"),
        ([("a", ["x", "y"])], [[0, 1], [0, 0]], "2 entries but there are 1"),
    ],
)
def test_fit_rejects_bad_input(seqs, inds, match):
    with pytest.raises(DataFormatError, match=match):
        IntentModel().fit(seqs, inds)


def test_bad_params_raise():
    with pytest.raises(ValueError, match="alpha"):
        IntentModel(alpha=-1).fit([("a", ["x"])])
    with pytest.raises(ValueError, match="unknown_subtask"):
        IntentModel(unknown_subtask="zero").fit([("a", ["x"])])
    with pytest.raises(ValueError, match="duration_penalty"):
        IntentModel(duration_penalty=1e300).fit([("a", ["x"])])


# ---------------------------------------------------------------- unknowns and the start


def test_unknown_adl_raises(model):
    with pytest.raises(UnknownLabelError, match="tie_shoes"):
        model.predict_proba_next("tie_shoes", "grasp")
    with pytest.raises(UnknownLabelError):
        model.transition_matrix("tie_shoes")


def test_unknown_previous_falls_back_to_prior(model):
    p = model.predict_proba_next("open_jar", "juggle", 1)
    np.testing.assert_allclose(list(p.values()), model.prior_["open_jar"])
    # The prior is the smoothed distribution of sub-tasks at t >= 1: grasp only starts trials.
    assert p["grasp"] < p["untwist"]
    strict = IntentModel(unknown_subtask="raise").fit(*corpus())
    with pytest.raises(UnknownLabelError, match="juggle"):
        strict.predict_next("open_jar", "juggle")


def test_start_of_trial_uses_first_segment_distribution(model):
    p = model.predict_proba_next("open_jar", None)
    np.testing.assert_allclose(list(p.values()), model.initial_["open_jar"])
    assert model.predict_next("open_jar", None) == "grasp"
    assert model.predict_proba_next_history("open_jar", []) == p


def test_subtask_never_seen_as_previous_backs_off_to_prior(model):
    # "release" ends every jar trial, so no transition leaves it.
    p = model.predict_proba_next("open_jar", "release", 0)
    np.testing.assert_allclose(list(p.values()), model.prior_["open_jar"])


def test_bad_indicator_value_raises(model):
    with pytest.raises(ValueError, match="indicator"):
        model.predict_proba_next("open_jar", "realign", 2)
    with pytest.raises(ValueError, match="indicator"):
        model.predict_proba_next("open_jar", "realign", "yes")


# ---------------------------------------------------------------- probabilities


@pytest.mark.parametrize("duration_aware", [False, True])
@pytest.mark.parametrize("use_indicator", [False, True])
def test_probabilities_sum_to_one(data, use_indicator, duration_aware):
    seqs, inds = data
    m = IntentModel(use_indicator=use_indicator, duration_aware=duration_aware).fit(seqs, inds)
    for adl in m.adls_:
        labels = m.labels(adl)
        for prev in [None, "unknown", *labels]:
            for ind in (None, 0, 1, 0.3):
                p = m.predict_proba_next(adl, prev, ind)
                assert list(p) == list(labels)
                assert sum(p.values()) == pytest.approx(1.0, abs=1e-12)
                assert min(p.values()) > 0
        for (adl2, seq), ind in zip(seqs, inds, strict=True):
            if adl2 == adl:
                proba = m.predict_proba_sequence(adl, seq, ind)
                np.testing.assert_allclose(proba.sum(axis=1), 1.0, atol=1e-12)
        _, mat = m.transition_matrix(adl)
        np.testing.assert_allclose(mat.sum(axis=1), 1.0, atol=1e-12)


def test_indicator_changes_prediction_on_loop_exit(model):
    assert model.predict_next("open_jar", "realign", 0) == "untwist"
    assert model.predict_next("open_jar", "realign", 1) == "place_cap"
    assert model.predict_next("comb_hair", "comb", 0) == "comb"
    assert model.predict_next("comb_hair", "comb", 1) == "put_down"
    # Without the indicator the Markov chain always predicts another round.
    markov = IntentModel(use_indicator=False).fit(*corpus())
    assert markov.predict_next("open_jar", "realign", 1) == "untwist"


def test_marginal_and_soft_indicator(model):
    p0 = np.array(list(model.predict_proba_next("open_jar", "realign", 0).values()))
    p1 = np.array(list(model.predict_proba_next("open_jar", "realign", 1).values()))
    pm = np.array(list(model.predict_proba_next("open_jar", "realign").values()))
    w = model.indicator_prior_["open_jar"][model.labels("open_jar").index("realign")]
    np.testing.assert_allclose(pm, (1 - w) * p0 + w * p1)
    ps = np.array(list(model.predict_proba_next("open_jar", "realign", 0.25).values()))
    np.testing.assert_allclose(ps, 0.75 * p0 + 0.25 * p1)
    # realign is the last repetition in about one round of 3.5: P(E = 1 | realign) near 0.3.
    assert 0.15 < w < 0.45


def test_indicator_noise_tempers_the_evidence(data):
    seqs, inds = data
    exact = IntentModel().fit(seqs, inds)
    noisy = IntentModel(indicator_noise=0.1).fit(seqs, inds)
    p_exact = exact.predict_proba_next("open_jar", "realign", 1)
    p_noisy = noisy.predict_proba_next("open_jar", "realign", 1)
    assert p_noisy["place_cap"] < p_exact["place_cap"]
    assert max(p_noisy, key=p_noisy.get) == "place_cap"
    # Bayes' rule with the prior P(E = 1 | realign) and a 10% flip rate.
    i = exact.labels("open_jar").index("realign")
    prior1 = exact.indicator_prior_["open_jar"][i]
    w = 0.9 * prior1 / (0.9 * prior1 + 0.1 * (1 - prior1))
    p0 = np.array(list(exact.predict_proba_next("open_jar", "realign", 0).values()))
    p1 = np.array(list(p_exact.values()))
    np.testing.assert_allclose(list(p_noisy.values()), (1 - w) * p0 + w * p1)
    # Soft values are taken as calibrated probabilities and not changed.
    assert noisy.predict_proba_next("open_jar", "realign", 0.3) == pytest.approx(
        exact.predict_proba_next("open_jar", "realign", 0.3)
    )
    with pytest.raises(ValueError, match="indicator_noise"):
        IntentModel(indicator_noise=0.5).fit(seqs, inds)


def test_indicator_on_a_non_recurrent_subtask_backs_off(model):
    # grasp never carries indicator 1 in training: its indicator-1 row is its indicator-free row.
    p1 = model.predict_proba_next("open_jar", "grasp", 1)
    p0 = model.predict_proba_next("open_jar", "grasp", 0)
    assert max(p1, key=p1.get) == "untwist"
    assert p1 == pytest.approx(p0, rel=0.05)


def test_fit_without_indicators_is_the_markov_chain(data):
    seqs, _ = data
    a = IntentModel(use_indicator=True).fit(seqs)
    b = IntentModel(use_indicator=False).fit(seqs)
    for adl in a.adls_:
        for prev in a.labels(adl):
            for ind in (0, 1, None):
                assert a.predict_proba_next(adl, prev, ind) == pytest.approx(
                    b.predict_proba_next(adl, prev), abs=0.02
                )


# ---------------------------------------------------------------- batch == single


@pytest.mark.parametrize(
    ("duration_aware", "noise"), [(False, 0.0), (True, 0.0), (False, 0.1), (True, 0.1)]
)
def test_batch_equals_single(data, duration_aware, noise):
    seqs, inds = data
    m = IntentModel(duration_aware=duration_aware, indicator_noise=noise).fit(seqs, inds)
    labels = m.labels("open_jar")
    prevs = [None, "juggle", *labels, *labels, *labels]
    indic = [None, 1] + [0] * len(labels) + [1] * len(labels) + [None] * len(labels)
    batch = m.predict_proba_next_batch("open_jar", prevs, indic)
    for row, prev, ind in zip(batch, prevs, indic, strict=True):
        np.testing.assert_allclose(row, list(m.predict_proba_next("open_jar", prev, ind).values()))
    assert m.predict_next_batch("open_jar", prevs, indic) == [
        m.predict_next("open_jar", p, i) for p, i in zip(prevs, indic, strict=True)
    ]
    np.testing.assert_allclose(
        m.predict_proba_next_batch("open_jar", prevs),
        [list(m.predict_proba_next("open_jar", p).values()) for p in prevs],
    )
    # Whole-trial predictions equal step-by-step history predictions.
    (adl, seq), ind = seqs[0], inds[0]
    proba = m.predict_proba_sequence(adl, seq, ind)
    for t in range(1, len(seq)):
        hist = m.predict_proba_next_history(adl, seq[:t], ind[:t])
        np.testing.assert_allclose(proba[t - 1], list(hist.values()))
    assert m.predict_sequence(adl, seq, ind) == [m.labels(adl)[c] for c in proba.argmax(axis=1)]


def test_transition_matrix_matches_predictions(model):
    labels, mat = model.transition_matrix("open_jar", 1)
    for i, prev in enumerate(labels):
        np.testing.assert_allclose(
            mat[i], list(model.predict_proba_next("open_jar", prev, 1).values())
        )
    _, marg = model.transition_matrix("open_jar")
    belief = np.eye(len(labels))[0] @ marg  # one forward step from "grasp"
    np.testing.assert_allclose(belief, list(model.predict_proba_next("open_jar", "grasp").values()))


# ---------------------------------------------------------------- duration-aware


@pytest.mark.parametrize("duration_model", ["empirical", "logistic"])
def test_duration_hazard_decreases_with_repeats(duration_model):
    seqs, _ = uniform_combs()
    m = IntentModel(duration_aware=True, use_indicator=False, duration_model=duration_model)
    m.fit(seqs)
    h = [m.hazard("comb_hair", "comb", k) for k in range(1, 8)]
    # 2..7 strokes, equally often: P(continue | k) = 1, 5/6, 4/5, 3/4, 2/3, 1/2, 0.
    assert all(a > b for a, b in itertools.pairwise(h)), h
    assert h[0] > 0.9 and h[-1] < 0.3
    # Non-recurrent sub-tasks get no hazard term.
    assert m.hazard("comb_hair", "pick_up", 1) is None
    assert IntentModel().fit(seqs).hazard("comb_hair", "comb", 1) is None
    # And the prediction follows it: continue early, stop after many strokes.
    assert m.predict_next_history("comb_hair", ["pick_up", "comb"]) == "comb"
    assert m.predict_next_history("comb_hair", ["pick_up"] + ["comb"] * 7) == "put_down"


def test_indicator_overrides_the_hazard():
    seqs, inds = uniform_combs()
    m = IntentModel(duration_aware=True).fit(seqs, inds)
    # Early in the loop the hazard says continue, but the indicator says this is the last stroke.
    assert m.hazard("comb_hair", "comb", 2) > 0.75
    assert m.predict_next_history("comb_hair", ["pick_up", "comb", "comb"], [0, 0, 1]) == "put_down"
    assert m.predict_next_history("comb_hair", ["pick_up", "comb", "comb"], [0, 0, 0]) == "comb"
    # Soft evidence mixes the two.
    hist = ["pick_up", "comb", "comb"]
    p0 = np.array(list(m.predict_proba_next_history("comb_hair", hist, [0, 0, 0]).values()))
    p1 = np.array(list(m.predict_proba_next_history("comb_hair", hist, [0, 0, 1]).values()))
    ps = np.array(list(m.predict_proba_next_history("comb_hair", hist, [0, 0, 0.4]).values()))
    np.testing.assert_allclose(ps, 0.6 * p0 + 0.4 * p1)


def test_duration_term_leaves_never_seen_continuations_small():
    # p is left for q at its first visit and revisited once: p -> p never happens.
    seqs = [("b", ["p", "q", "p", "q", "r"])] * 3
    m = IntentModel(duration_aware=True).fit(seqs, [[0, 0, 0, 1, 0]] * 3)
    assert m.predict_proba_next_history("b", ["p"])["p"] < 0.05
    assert m.predict_next_history("b", ["p", "q", "p", "q"], [0, 0, 0, 1]) == "r"


def test_duration_beats_markov_chain_without_indicator():
    train_seqs, _ = corpus(seed=2, n=20)
    test_seqs, _ = corpus(seed=3, n=20)
    markov = IntentModel(use_indicator=False).fit(train_seqs).score(test_seqs)
    duration = IntentModel(use_indicator=False, duration_aware=True).fit(train_seqs)
    assert duration.score(test_seqs) > markov + 0.02


def test_indicator_model_is_exact_on_ideal_input():
    train_seqs, train_inds = corpus(seed=2, n=10)
    test_seqs, test_inds = corpus(seed=3, n=10)
    for duration_aware in (False, True):
        m = IntentModel(duration_aware=duration_aware).fit(train_seqs, train_inds)
        assert m.score(test_seqs, test_inds) == 1.0


# ---------------------------------------------------------------- persistence


def _through_json(meta: dict, arrays: dict) -> tuple[dict, dict]:
    return json.loads(json.dumps(meta)), {k: v.copy() for k, v in arrays.items()}


@pytest.mark.parametrize(
    ("duration_aware", "duration_model", "noise"),
    [(False, "empirical", 0.0), (True, "empirical", 0.0), (True, "logistic", 0.2)],
)
def test_state_round_trip_gives_identical_predictions(data, duration_aware, duration_model, noise):
    seqs, inds = data
    m = IntentModel(
        alpha=0.3, duration_aware=duration_aware, duration_model=duration_model,
        indicator_noise=noise,
    ).fit(seqs, inds)
    meta, arrays = m.to_state()
    assert meta["type"] == "IntentModel" and meta["version"] == 1
    assert all(a.dtype == np.int64 for a in arrays.values())
    m2 = IntentModel.from_state(*_through_json(meta, arrays))
    assert m2.get_params() == m.get_params()
    assert m2.adls_ == m.adls_ and m2.n_sequences_ == m.n_sequences_
    for adl in m.adls_:
        assert m2.labels(adl) == m.labels(adl)
        np.testing.assert_array_equal(m2.conditional_[adl], m.conditional_[adl])
        np.testing.assert_array_equal(m2.initial_[adl], m.initial_[adl])
        np.testing.assert_array_equal(m2.transition_matrix(adl, 0.3)[1],
                                      m.transition_matrix(adl, 0.3)[1])
    for (adl, seq), ind in zip(seqs, inds, strict=True):
        np.testing.assert_array_equal(
            m2.predict_proba_sequence(adl, seq, ind), m.predict_proba_sequence(adl, seq, ind)
        )


def _set(meta, arrays, path, value):
    if path[0] == "arrays":
        if value is None:
            del arrays[path[1]]
        elif callable(value):
            arrays[path[1]] = value(arrays[path[1]])
        else:
            arrays[path[1]] = value
        return
    node = meta
    for key in path[:-1]:
        node = node[key]
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def _neg(a):
    a = a.copy()
    a.flat[0] = -1
    return a


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        (("type",), "Other", "type"),
        (("version",), 99, "version"),
        (("extra",), 1, "extra"),
        (("params", "alpha"), -1.0, "params/alpha"),
        (("params", "alpha"), float("inf"), "params/alpha"),
        (("params", "alpha"), 1e300, "params/alpha"),
        (("params", "use_indicator"), "yes", "use_indicator"),
        (("params", "duration_model"), "tabular", "duration_model"),
        (("params", "indicator_noise"), 0.5, "indicator_noise"),
        (("params", "pickle"), True, "pickle"),
        (("params", "unknown_subtask"), None, "unknown_subtask"),
        (("adls",), [], "adls"),
        (("adls", 0, "labels"), ["grasp", "grasp", "a", "b", "c"], "duplicate"),
        (("adls", 0, "labels"), ["grasp"], "adl0/first_counts"),
        (("adls", 0, "labels"), "grasp", "adls/0/labels"),
        (("adls", 0, "other"), 1, "adls/0/other"),
        (("adls", 1, "name"), "open_jar", "duplicate ADL"),
        (("adls", 0, "n_sequences"), True, "n_sequences"),
        (("adls", 0, "n_sequences"), 11, "n_sequences=11"),
        (("arrays", "adl0/first_counts"), _neg, "adl0/first_counts"),
        (("arrays", "adl0/first_counts"), lambda a: a.astype(np.float64), "dtype"),
        (("arrays", "adl0/first_counts"), lambda a: a * 10**10, "above"),
        (("arrays", "adl0/transition_counts"), lambda a: a[:, :1], "shape"),
        (("arrays", "adl0/transition_counts"), None, "missing"),
        (("arrays", "adl0/visit_counts"), lambda a: a[:, :0], "visit count"),
        (("arrays", "adl0/visit_counts"), lambda a: a + 1, "without duration_aware"),
        (("arrays", "adl5/visit_counts"), np.zeros(3, dtype=np.int64), "unexpected"),
        (("arrays", "adl0/first_counts"), np.array(["a"] * 5), "dtype"),
    ],
)
def test_tampered_state_raises(model, path, value, match):
    meta, arrays = _through_json(*model.to_state())
    _set(meta, arrays, path, value)
    with pytest.raises(ModelFormatError, match=match):
        IntentModel.from_state(meta, arrays)


def test_tampered_duration_counts_raise(data):
    seqs, inds = data
    meta, arrays = IntentModel(duration_aware=True).fit(seqs, inds).to_state()
    bad = dict(arrays, **{"adl1/visit_counts": _neg(arrays["adl1/visit_counts"])})
    with pytest.raises(ModelFormatError, match="adl1/visit_counts"):
        IntentModel.from_state(meta, bad)
    bad = dict(arrays, **{"adl1/visit_counts": arrays["adl1/visit_counts"][:2]})
    with pytest.raises(ModelFormatError, match="adl1/visit_counts"):
        IntentModel.from_state(meta, bad)
    no_indicator = IntentModel(use_indicator=False).fit(seqs).to_state()
    bad = dict(no_indicator[1], **{"adl0/transition_counts": arrays["adl0/transition_counts"]})
    with pytest.raises(ModelFormatError, match="without use_indicator"):
        IntentModel.from_state(no_indicator[0], bad)


def test_from_state_rejects_non_mappings():
    with pytest.raises(ModelFormatError):
        IntentModel.from_state([1, 2], {})
    meta, _ = IntentModel().fit([("a", ["x", "y"])]).to_state()
    with pytest.raises(ModelFormatError):
        IntentModel.from_state(meta, [1, 2])


def test_whatever_loads_predicts():
    """Extreme but accepted counts (huge, all zero with alpha = 0) give finite predictions."""
    seqs = [("a", ["x", "y", "y", "z"]), ("a", ["x", "y", "z"])]
    for params in ({"alpha": 0.0}, {"duration_aware": True, "duration_penalty": 0.0}):
        meta, arrays = IntentModel(**params).fit(seqs, [[0, 0, 1, 0], [0, 1, 0]]).to_state()
        arrays = {k: v * 10**8 for k, v in arrays.items()}
        meta["adls"][0]["n_sequences"] = 2 * 10**8
        m = IntentModel.from_state(meta, arrays)
        for prev in (None, "x", "y", "z", "w"):
            p = m.predict_proba_next("a", prev, 0.5)
            assert np.isfinite(list(p.values())).all()
        assert np.isfinite(m.predict_proba_sequence("a", ["x", "y", "y", "y"])).all()


def test_fits_a_load_sequences_corpus(tmp_path):
    from shared_control.data import load_sequences

    seqs, _ = corpus(seed=6, n=5)
    lines = [
        json.dumps(
            {
                "trial": f"t{n}",
                "subject": "S1",
                "activity": adl,
                "segments": [[label, 20] for label in seq],
            }
        )
        for n, (adl, seq) in enumerate(seqs)
    ]
    path = tmp_path / "corpus.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    loaded = load_sequences(path)
    assert loaded == seqs
    m = IntentModel().fit(loaded)  # plain sequences: no indicators
    assert m.score(loaded) > 0.8
    assert m.predict_next("comb_hair", "pick_up") == "comb"
