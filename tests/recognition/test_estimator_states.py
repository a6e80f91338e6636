"""to_state / from_state of every recognition estimator: round trips and tampered states."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from recognition_data import DIM, NK, adl_dataset, motions

from shared_control.errors import ModelFormatError, UnknownLabelError
from shared_control.recognition import (
    ADLRecognizer,
    CompiledSubtask,
    HDCClassifier,
    SubtaskClassifier,
)


def _panel(seed=0, n=40, c=6, t=12):
    rng = np.random.default_rng(seed)
    y = np.arange(n) % 3
    X = rng.random((n, c, t)) + y[:, None, None] * np.linspace(0, 1, c)[None, :, None]
    return X, y


@pytest.fixture(scope="module")
def hdc():
    X, y = _panel()
    return HDCClassifier(dim=DIM, ngram=3, random_state=0).fit(X, np.array(["p", "q", "r"])[y])


@pytest.fixture(scope="module")
def adl():
    data = adl_dataset()
    return ADLRecognizer(dim=DIM, window_frames=40, step_frames=20, ngram=3,
                         indicator_frames=10, random_state=0).fit(data.exclude(trials=3))


@pytest.fixture(scope="module")
def subtask():
    X, y = motions()
    return SubtaskClassifier(n_kernels=NK, random_state=0).fit(X, y)


def _roundtrip(est):
    meta, arrays = est.to_state()
    import json

    meta = json.loads(json.dumps(meta))  # JSON-able, and what a file gives back
    for k, v in arrays.items():
        assert isinstance(v, np.ndarray) and v.dtype.kind in "biuf", k
    return type(est).from_state(meta, {k: v.copy() for k, v in arrays.items()})


def test_hdc_roundtrip_identical(hdc):
    X, _ = _panel(seed=1)
    back = _roundtrip(hdc)
    np.testing.assert_array_equal(back.predict(X), hdc.predict(X))
    np.testing.assert_array_equal(back.predict_proba(X), hdc.predict_proba(X))
    np.testing.assert_array_equal(back.encode(X), hdc.encode(X))
    assert back.classes_.dtype.kind == "U"


def test_hdc_roundtrip_int_labels_and_online_update():
    X, y = _panel()
    clf = HDCClassifier(dim=DIM, ngram=2, random_state=1).partial_fit(X[:20], y[:20],
                                                                       classes=[0, 1, 2])
    back = _roundtrip(clf)
    assert back.classes_.dtype.kind == "i"
    clf.partial_fit(X[20:], y[20:])
    back.partial_fit(X[20:], y[20:])
    np.testing.assert_array_equal(back.predict_proba(X), clf.predict_proba(X))


def test_adl_roundtrip_identical(adl):
    data = adl_dataset()
    back = _roundtrip(adl)
    t = data.select(trials=3).trials[0]
    W = adl.windows_from_trial(t)
    np.testing.assert_array_equal(back.predict_proba(W), adl.predict_proba(W))
    emg = t.emg.T[:, :60]
    for a in ("a", "b"):
        np.testing.assert_array_equal(back.indicator_states(emg, a, ["x", "y", "reach"]),
                                      adl.indicator_states(emg, a, ["x", "y", "reach"]))
    assert set(back.indicators_) == set(adl.indicators_)
    # the indicators share the restored ADL classifier's encoder, not a copy
    for ind in back.indicators_.values():
        assert ind.channel_vectors_ is back.classifier_.channel_vectors_


def test_subtask_and_compiled_roundtrip_identical(subtask):
    X, _ = motions(seed=3)
    back = _roundtrip(subtask)
    np.testing.assert_array_equal(back.predict_proba(X), subtask.predict_proba(X))
    np.testing.assert_array_equal(back.predict(X), subtask.predict(X))
    comp = subtask.compile(["shake", "other", "still", "sway"])
    cback = _roundtrip(comp)
    np.testing.assert_array_equal(cback.predict_proba(X), comp.predict_proba(X))
    assert cback.labels == ("shake", "other", "still", "sway")


def _tamper_cases():
    # (estimator fixture, where, key, new value, words expected in the message)
    return [
        ("hdc", "meta", ("params", "temperature"), None, "temperature"),
        ("hdc", "meta", ("params", "dim"), 0, "dim"),
        ("hdc", "meta", ("params", "ngram"), "3", "ngram"),
        ("hdc", "meta", ("type",), "ADLRecognizer", "type"),
        ("hdc", "meta", ("version",), 99, "version"),
        ("hdc", "meta", ("classes", "values"), ["q", "p", "r"], "sorted"),
        ("hdc", "meta", ("n_channels",), 7, "channel"),
        ("hdc", "arrays", "channel_low", np.full(6, np.nan), "channel_low"),
        ("hdc", "arrays", "channel_vectors", np.zeros((6, 3), np.uint64), "channel_vectors"),
        ("hdc", "arrays", "level_vectors", np.zeros((21, 16), np.float64), "level_vectors"),
        ("hdc", "arrays", "n_examples", np.array([1, 2, 3]), "n_examples"),
        ("hdc", "arrays", "memory/counts", None, "counts"),
        ("hdc", "arrays", "spatial_tie", None, "spatial_tie"),
        ("adl", "meta", ("params", "prototypes"), "cluster", "prototypes"),
        ("adl", "meta", ("params", "indicator_frames"), -1, "indicator_frames"),
        ("adl", "meta", ("classifier", "params", "ngram"), 4, "ngram"),
        ("adl", "meta", ("indicator_adls",), ["a", "zzz"], "indicator"),
        ("adl", "meta", ("recurrent",), {"zzz": ["x"]}, "recurrent"),
        ("subtask", "meta", ("compiled", "std_frames"), -1, "std_frames"),
        ("subtask", "meta", ("compiled", "temperature"), None, "temperature"),
        ("subtask", "meta", ("compiled", "features"), ["raw", "fft"], "features"),
        ("subtask", "meta", ("compiled", "kind"), "svm", "kind"),
        ("subtask", "meta", ("params", "n_kernels"), 3, "n_kernels"),
        ("subtask", "arrays", "compiled/dilations", None, "dilations"),
        ("subtask", "arrays", "compiled/channel_indices", "big", "channel_indices"),
        ("subtask", "arrays", "compiled/biases", "nan", "biases"),
        ("subtask", "arrays", "compiled/coef", "short", "coef"),
        ("subtask", "arrays", "compiled/scale", "zero", "scale"),
    ]


@pytest.mark.parametrize("name,where,key,value,words", _tamper_cases())
def test_tampered_state_is_refused(request, name, where, key, value, words):
    est = request.getfixturevalue(name)
    meta, arrays = est.to_state()
    meta = copy.deepcopy(meta)
    arrays = {k: v.copy() for k, v in arrays.items()}
    if where == "meta":
        d = meta
        for k in key[:-1]:
            d = d[k]
        d[key[-1]] = value
    elif value is None:
        del arrays[key]
    elif isinstance(value, str):
        a = arrays[key]
        if value == "big":
            arrays[key] = a + a.dtype.type(1000)
        elif value == "nan":
            arrays[key] = a.copy()
            arrays[key][0] = np.nan
        elif value == "short":
            arrays[key] = a[:, :-1]
        else:
            arrays[key] = a * 0
    else:
        arrays[key] = value
    with pytest.raises(ModelFormatError, match=words):
        type(est).from_state(meta, arrays)


def test_missing_and_unknown_fields(hdc):
    meta, arrays = hdc.to_state()
    with pytest.raises(ModelFormatError, match="memory"):
        HDCClassifier.from_state({k: v for k, v in meta.items() if k != "memory"}, arrays)
    with pytest.raises(ModelFormatError, match="extra"):
        HDCClassifier.from_state({**meta, "extra": 1}, arrays)
    with pytest.raises(ModelFormatError, match="encoder_from"):
        HDCClassifier.from_state(*hdc.to_state(include_encoder=False))


def test_compile_labels_and_kernel(subtask):
    with pytest.raises(UnknownLabelError, match="still"):
        subtask.compile(["shake", "sway"])
    rocket = SubtaskClassifier(kernel="rocket", n_kernels=50, random_state=0)
    X, y = motions()
    rocket.fit(X, y)
    with pytest.raises(ValueError, match="MiniRocket"):
        rocket.compile()
    with pytest.raises(ValueError, match="MiniRocket"):
        rocket.to_state()


def test_compiled_matches_aeon_transform(subtask):
    """Fails loudly when aeon changes the MiniRocket internals CompiledSubtask calls."""
    from shared_control.recognition import derived_channels
    from shared_control.recognition._compiled import aeon_kernel

    multi, uni, indices = aeon_kernel()
    assert callable(multi) and callable(uni)
    assert indices.shape == (84, 3)
    X, _ = motions(seed=5)
    comp = subtask.compile()
    Z = derived_channels(X, comp.features, comp.std_frames)
    ref = subtask.transformer_.transform(Z)  # aeon's public transform
    np.testing.assert_array_equal(comp.transform(X), ref)
    d = subtask.estimator_.decision_function(subtask.scaler_.transform(ref.astype(float)))
    np.testing.assert_allclose(comp.decision(X), d, rtol=1e-9, atol=1e-9)


def test_compiled_rejects_bad_windows(subtask):
    comp = subtask.compile()
    assert isinstance(comp, CompiledSubtask)
    X, _ = motions()
    with pytest.raises(ValueError, match="shape"):
        comp.predict_proba(X[:, :2])
    with pytest.raises(ValueError, match="frames"):
        comp.predict_proba(X[:, :, :8])
    bad = X.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        comp.predict_proba(bad)
