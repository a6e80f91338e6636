"""ReactiveRecall: layout of the program vectors, recall, bad input, persistence."""

import json
from typing import ClassVar

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from shared_control.data import FORCE_STATES, default_profile
from shared_control.errors import ModelFormatError, SharedControlError, UnknownLabelError
from shared_control.recall import VARIANTS, ReactiveRecall


class FakeProfile:
    """A tiny duck-typed profile: 2 ADLs, 5 sub-tasks (2 force-independent), 5 actuations."""

    actuations = ("open_hand", "power_grasp", "tighten_grip", "hold", "key_grip")
    safe_actuation = "hold"
    adls = ("drink", "write")
    _table: ClassVar[dict] = {
        ("drink", "reach"): ("open_hand",) * 4,
        ("drink", "grasp"): ("open_hand", "power_grasp", "tighten_grip", "hold"),
        ("drink", "sip"): ("hold",) * 4,
        ("write", "reach"): ("open_hand", "key_grip", "tighten_grip", "hold"),
        ("write", "scribble"): ("open_hand", "key_grip", "tighten_grip", "key_grip"),
    }
    _fi: ClassVar[set] = {("drink", "reach"), ("drink", "sip")}

    def subtasks(self, adl):
        return tuple(s for a, s in self._table if a == adl)

    def is_force_independent(self, adl, subtask):
        return (adl, subtask) in self._fi

    def actuation(self, adl, subtask, force_state):
        return self._table[(adl, subtask)][FORCE_STATES.index(force_state)]


@pytest.fixture(scope="module")
def paper():
    return default_profile()


@pytest.fixture(scope="module")
def fitted(paper):
    return ReactiveRecall("two_pv", dim=2048, random_state=0).fit(paper)


def test_n_items_on_the_paper_profile(paper):
    expected = {"naive": (300,), "pruned": (234,), "two_pv": (212, 22)}
    for variant, n_items in expected.items():
        rr = ReactiveRecall(variant, dim=1024, random_state=0).fit(paper)
        assert rr.n_items_ == n_items
        assert rr.pvs_.shape == (len(n_items), 16)
    for variant in ("per_adl", "corrected"):
        rr = ReactiveRecall(variant, dim=1024, random_state=0).fit(paper)
        assert len(rr.n_items_) == len(paper.adls) == 6
        assert sum(rr.n_items_) == 234
        assert rr.pv_names_ == paper.adls


@pytest.mark.parametrize("variant", VARIANTS)
def test_small_profile_recalls_everything_at_large_dim(variant):
    prof = FakeProfile()
    rr = ReactiveRecall(variant, dim=2048, random_state=1).fit(prof)
    assert rr.recall_accuracy() == 1.0
    assert set(rr.recall_accuracy(per_pv=True).values()) == {1.0}
    for (adl, sub), row in FakeProfile._table.items():
        for f, act in zip(FORCE_STATES, row, strict=True):
            got, conf = rr.recall(adl, sub, f)
            assert got == act
            assert 0.0 < conf <= 1.0
    # force-independent sub-tasks also answer without a force state
    assert rr.recall("drink", "sip", None)[0] == "hold"


def test_small_profile_layouts():
    prof = FakeProfile()
    n = {v: ReactiveRecall(v, dim=256, random_state=0).fit(prof).n_items_ for v in VARIANTS}
    assert n["naive"] == (20,)
    assert n["pruned"] == (14,)
    assert n["two_pv"] == (12, 2)
    assert n["per_adl"] == n["corrected"] == (6, 8)


def test_paper_profile_at_d10000_two_pv(paper):
    rr = ReactiveRecall("two_pv", dim=10_000, random_state=0).fit(paper)
    per_pv = rr.recall_accuracy(per_pv=True)
    assert per_pv["pv2"] == 1.0
    assert per_pv["pv1"] >= 0.99
    assert rr.recall_accuracy() >= 0.99


def test_beyond_paper_variants_reach_the_paper_accuracy_at_a_fifth_of_d(paper):
    assert ReactiveRecall("per_adl", dim=2048, random_state=0).fit(paper).recall_accuracy() >= 0.984
    assert ReactiveRecall("corrected", dim=1024, random_state=0).fit(paper).recall_accuracy() == 1.0
    # the paper's model is far from that at D = 2048
    assert ReactiveRecall("two_pv", dim=2048, random_state=0).fit(paper).recall_accuracy() < 0.9


def test_unknown_labels_raise_naming_them(fitted):
    with pytest.raises(UnknownLabelError, match="unknown ADL 'juggle'"):
        fitted.recall("juggle", "reach_jar", "touch")
    with pytest.raises(UnknownLabelError, match="unknown sub-task 'dance' of ADL 'open_jar'"):
        fitted.recall("open_jar", "dance", "touch")
    # sub-tasks belong to their ADL: open_jar's reach_jar is not a comb_hair sub-task
    with pytest.raises(UnknownLabelError, match="reach_jar"):
        fitted.recall("comb_hair", "reach_jar", "touch")
    with pytest.raises(UnknownLabelError, match="unknown force state 'squeezing'"):
        fitted.recall("open_jar", "grasp_jar", "squeezing")
    with pytest.raises(UnknownLabelError, match="force-dependent"):
        fitted.recall("open_jar", "grasp_jar", None)
    with pytest.raises(UnknownLabelError, match="unknown ADL"):
        fitted.recall(["open_jar"], "grasp_jar", "touch")
    with pytest.raises(UnknownLabelError, match="unknown force state 'wet'"):
        fitted.recall_batch([("open_jar", "grasp_jar", "touch"), ("open_jar", "grasp_jar", "wet")])


def test_not_fitted_and_bad_params():
    with pytest.raises(NotFittedError):
        ReactiveRecall().recall("a", "b", "touch")
    with pytest.raises(NotFittedError):
        ReactiveRecall().recall_accuracy()
    with pytest.raises(ValueError, match="unknown variant"):
        ReactiveRecall("three_pv").fit(FakeProfile())
    with pytest.raises(ValueError, match="dim"):
        ReactiveRecall(dim=10).fit(FakeProfile())


def test_inconsistent_force_independent_flag_is_rejected():
    class Bad(FakeProfile):
        _fi: ClassVar[set] = {("drink", "grasp")}

    with pytest.raises(ValueError, match=r"drink/grasp.*force-independent"):
        ReactiveRecall(dim=256).fit(Bad())


def test_confidence_in_range_and_higher_when_correct(paper, fitted):
    queries = [(a, s, f) for a, s, f, _ in paper.items()]
    truth = np.array([act for *_, act in paper.items()])
    acts, conf = fitted.recall_batch(queries)
    assert conf.shape == (300,) and np.all(conf >= -1) and np.all(conf <= 1)
    ok = acts == truth
    assert 0.5 < ok.mean() < 1.0  # D = 2048 is below the capacity of PV1: some errors
    assert conf[ok].mean() > conf[~ok].mean() + 0.005
    # recall_batch agrees with recall, in both calling forms
    for k in (0, 57, 123, 299):
        assert fitted.recall(*queries[k]) == (acts[k], conf[k])
    a2, c2 = fitted.recall_batch(*zip(*queries, strict=True))
    assert np.array_equal(a2, acts) and np.array_equal(c2, conf)
    assert fitted.recall_accuracy() == pytest.approx(ok.mean())


def test_determinism_with_random_state(paper):
    a = ReactiveRecall("two_pv", dim=1024, random_state=7).fit(paper)
    b = ReactiveRecall("two_pv", dim=1024, random_state=7).fit(paper)
    c = ReactiveRecall("two_pv", dim=1024, random_state=8).fit(paper)
    assert np.array_equal(a.pvs_, b.pvs_)
    assert np.array_equal(a.actuation_vectors_, b.actuation_vectors_)
    assert not np.array_equal(a.pvs_, c.pvs_)
    assert a.recall_accuracy(per_pv=True) == b.recall_accuracy(per_pv=True)
    gen_a = ReactiveRecall("corrected", dim=512, random_state=np.random.default_rng(3)).fit(paper)
    gen_b = ReactiveRecall("corrected", dim=512, random_state=np.random.default_rng(3)).fit(paper)
    assert np.array_equal(gen_a.pvs_, gen_b.pvs_)


def test_pv_is_the_majority_of_the_bindings():
    # one odd-sized PV checked bit by bit against Eq. 1 written out with unpacked bits
    from shared_control.hdc import unpack

    prof = FakeProfile()
    dim = 200  # not a multiple of 64: padding must stay zero
    rr = ReactiveRecall("pruned", dim=dim, random_state=5).fit(prof)
    bits = {k: unpack(v, dim).astype(int) for k, v in (
        ("adl", rr.adl_vectors_), ("sub", rr.subtask_vectors_), ("f", rr.force_vectors_),
        ("act", rr.actuation_vectors_))}
    rows = []
    for i, (adl, _sub) in enumerate(rr.subtasks_):
        states = [0] if rr.force_independent_[i] else range(4)
        for j in states:
            act = rr.table_[i, j]
            rows.append(bits["adl"][rr.adls_.index(adl)] ^ bits["sub"][i] ^ bits["f"][j]
                        ^ bits["act"][act])
    assert len(rows) == 14  # even: ties broken at random, so compare only decided bits
    counts = np.sum(rows, axis=0)
    pv = unpack(rr.pvs_, dim)[0]
    decided = counts != 7
    assert np.array_equal(pv[decided], (counts[decided] > 7).astype(np.uint8))
    assert rr.pvs_[0, -1] >> np.uint64(dim % 64) == 0


# -- persistence ---------------------------------------------------------------------------------

def _json(state):
    meta, arrays = state
    return json.loads(json.dumps(meta)), {k: v.copy() for k, v in arrays.items()}


def _same(other, rr, paper):
    assert other.variant == rr.variant and other.dim_ == rr.dim_
    assert other.get_params() == rr.get_params()
    assert other.n_items_ == rr.n_items_ and other.pv_names_ == rr.pv_names_
    assert np.array_equal(other.pvs_, rr.pvs_)
    assert other.safe_actuation_ == paper.safe_actuation
    assert other.recall_accuracy(per_pv=True) == rr.recall_accuracy(per_pv=True)
    queries = list(paper.items())[::7]
    got = other.recall_batch([(a, s, f) for a, s, f, _ in queries])
    want = rr.recall_batch([(a, s, f) for a, s, f, _ in queries])
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


@pytest.mark.parametrize("variant", ["two_pv", "corrected"])
def test_state_round_trip(paper, variant):
    rr = ReactiveRecall(variant, dim=1000, random_state=2).fit(paper)
    meta, arrays = rr.to_state()
    assert meta["type"] == "ReactiveRecall" and meta["version"] == 1
    assert sorted(arrays) == sorted(
        ["pvs", "adl_vectors", "subtask_vectors", "force_vectors", "actuation_vectors"])
    _same(ReactiveRecall.from_state(*_json((meta, arrays))), rr, paper)


def test_save_load_round_trip(paper, tmp_path):
    rr = ReactiveRecall("per_adl", dim=1000, random_state=2).fit(paper)
    out = rr.save(tmp_path / "recall")
    _same(ReactiveRecall.load(out), rr, paper)
    with pytest.raises(SharedControlError):
        rr.save(tmp_path / "recall")  # an existing model is replaced only with force=True
    rr.save(tmp_path / "recall", force=True)
    _same(ReactiveRecall.load(out), rr, paper)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "manifest.json").write_text("{not json")
    with pytest.raises(ModelFormatError, match="junk"):
        ReactiveRecall.load(junk)


def test_tampering_is_detected(paper):
    rr = ReactiveRecall("two_pv", dim=1000, random_state=2).fit(paper)
    meta, good = _json(rr.to_state())

    def expect(arrays, match, m=None):
        with pytest.raises(ModelFormatError, match=match):
            ReactiveRecall.from_state(meta if m is None else m, arrays)

    expect({**good, "pvs": good["pvs"].astype(np.int64)}, "pvs.*dtype")
    expect({**good, "pvs": good["pvs"][:1]}, r"pvs.*shape \(1, 16\), expected \(2, 16\)")
    expect({**good, "actuation_vectors": good["actuation_vectors"][:, :15]}, "actuation_vectors")
    padded = good["force_vectors"].copy()
    padded[0, -1] |= np.uint64(1) << np.uint64(63)  # bit 1023 > dim = 1000
    expect({**good, "force_vectors": padded}, "padding bits")
    flipped = good["pvs"].copy()
    flipped[0, 3] ^= np.uint64(1)
    expect({**good, "pvs": flipped}, "checksum")
    expect({k: v for k, v in good.items() if k != "pvs"}, "'pvs': missing")
    expect({**good, "extra": np.zeros(1)}, "'extra': unexpected")
    expect(["not", "a", "mapping"], "mapping")
    expect({**good, "pvs": np.array([object()] * 32, dtype=object).reshape(2, 16)}, "dtype")

    def edited(change):
        m = json.loads(json.dumps(meta))
        change(m)
        return m

    cases = [
        (lambda m: m["subtasks"][0]["actuation"].__setitem__(0, "moonwalk"),
         "subtasks/0.*unknown actuation 'moonwalk'"),
        (lambda m: m["adls"].__setitem__(1, m["adls"][0]), "adls.*repeats names"),
        (lambda m: m.__setitem__("n_items", [300]), "n_items"),
        (lambda m: m.__setitem__("variant", "naive"), "pvs.*shape|pv_names"),
        (lambda m: m.__setitem__("variant", "best"), "variant"),
        (lambda m: m.__setitem__("dim", True), "'dim': must be int"),
        (lambda m: m.__setitem__("dim", 10**15), "shape"),
        (lambda m: m.__setitem__("safe_actuation", "fly"), "safe_actuation"),
        (lambda m: m.__setitem__("type", "IntentModel"), "type"),
        (lambda m: m.__setitem__("version", 2), "version"),
        (lambda m: m.__setitem__("colour", "red"), "colour"),
        (lambda m: m.pop("checksum"), "checksum"),
        (lambda m: m.__setitem__("random_state", "seed"), "random_state"),
        (lambda m: m["subtasks"][1].__setitem__("force_independent", True),
         "subtasks/1.*force-independent sub-task with varying"),
    ]
    for change, match in cases:
        expect(good, match, edited(change))
