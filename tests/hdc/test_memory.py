"""Item, level and associative memories."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared_control import hdc


def test_item_memory_reproducible_and_stable_under_additions():
    a = hdc.ItemMemory(["x", "y", "z"], 2048, random_state=3)
    b = hdc.ItemMemory(["x", "y", "z", "w"], 2048, random_state=3)
    c = hdc.ItemMemory(["x", "y", "z"], 2048, random_state=4)
    assert np.array_equal(a["y"], b["y"])
    assert not np.array_equal(a["y"], c["y"])
    assert np.array_equal(a.get(["z", "x"]), np.stack([a["z"], a["x"]]))
    assert "w" in b and "w" not in a and len(b) == 4


def test_item_memory_cleanup_recovers_noisy_symbol():
    dim = 4096
    mem = hdc.ItemMemory([f"s{i}" for i in range(19)], dim, random_state=0)
    noise = hdc.pack(np.random.default_rng(1).random(dim) < 0.3)
    name, sim = mem.cleanup(hdc.bind(mem["s7"], noise))
    assert name == "s7"
    assert 0.65 < sim < 0.75
    idx, sims = mem.cleanup_batch(mem.vectors)
    assert np.array_equal(idx, np.arange(19)) and sims.shape == (19, 19)


def test_item_memory_errors():
    with pytest.raises(ValueError, match="distinct"):
        hdc.ItemMemory(["a", "a"], 64)
    mem = hdc.ItemMemory(["a"], 64, random_state=0)
    with pytest.raises(KeyError, match="unknown symbol 'b'"):
        mem["b"]
    bad = mem.vectors.copy()
    with pytest.raises(ValueError, match="shape"):
        hdc.ItemMemory.from_vectors(["a", "b"], bad, 64)
    pad = hdc.random(1, 60, 0)
    pad[0, -1] |= np.uint64(1) << np.uint64(63)
    with pytest.raises(ValueError, match="padding"):
        hdc.ItemMemory.from_vectors(["a"], pad, 60)


@settings(max_examples=15, deadline=None)
@given(n_levels=st.integers(2, 40), seed=st.integers(0, 10_000),
       dim=st.sampled_from([1000, 2048, 10_000]))
def test_level_memory_similarity_falls_monotonically(n_levels, seed, dim):
    lm = hdc.LevelMemory(n_levels, dim, random_state=seed)
    sims = hdc.similarity(lm.vectors[0], lm.vectors, dim)
    assert np.all(np.diff(sims) < 0)
    assert sims[-1] == pytest.approx(0.5, abs=1 / dim)  # ends orthogonal: D/2 bits flipped
    mid = hdc.similarity(lm.vectors[n_levels // 2], lm.vectors, dim)
    d = np.abs(np.arange(n_levels) - n_levels // 2)
    order = np.argsort(d, kind="stable")
    assert np.all(np.diff(mid[order][np.r_[True, np.diff(d[order]) > 0]]) < 0)


def test_level_memory_quantize_clips_and_rejects_nan():
    lm = hdc.LevelMemory(11, 256, low=-1.0, high=1.0, random_state=0)
    assert list(lm.quantize([-5, -1, 0, 0.99, 7])) == [0, 0, 5, 10, 10]
    per_channel = lm.quantize([[0.5, 0.5]], low=[0.0, 0.5], high=[1.0, 1.5])
    assert per_channel.tolist() == [[5, 0]]
    with pytest.raises(ValueError, match="NaN"):
        lm.quantize([0.1, np.nan])
    with pytest.raises(ValueError, match="n_levels"):
        hdc.LevelMemory(1, 256)
    with pytest.raises(ValueError, match="low < high"):
        hdc.LevelMemory(4, 256, low=1.0, high=1.0)


def test_associative_memory_online_update():
    dim = 2048
    protos = hdc.random(3, dim, 0)
    rng = np.random.default_rng(1)

    def noisy(p, k):
        flips = hdc.pack(rng.random((k, dim)) < 0.35)
        return hdc.bind(np.broadcast_to(p, flips.shape), flips)

    am = hdc.AssociativeMemory(dim, random_state=0)
    am.add("a", noisy(protos[0], 9))
    am.add("b", noisy(protos[1], 9))
    assert am.predict(noisy(protos[0], 5)) == ["a"] * 5
    before = am.prototypes.copy()
    am.add("c", noisy(protos[2], 9))  # a class added after finalising
    assert am.prototypes.shape == (3, hdc.n_words(dim))
    assert np.array_equal(am.prototypes[:2], before)
    assert am.predict(noisy(protos[2], 5)) == ["c"] * 5
    assert am.n_examples.tolist() == [9, 9, 9]
    with pytest.raises(ValueError, match="empty"):
        hdc.AssociativeMemory(64).finalize()


def _small_memory(dim=200):
    am = hdc.AssociativeMemory(dim, random_state=5)
    vecs = hdc.random(7, dim, 2)
    am.add(3, vecs[:4])
    am.add(0, vecs[4:6])  # an even count: ties decided by the tie vector
    am.add("c", vecs[6])
    return am, vecs


def test_associative_memory_state_round_trip_gives_identical_predictions():
    import json

    am, vecs = _small_memory()
    meta, arrays = am.to_state()
    json.dumps(meta)
    assert meta["type"] == "AssociativeMemory" and meta["classes"] == [3, 0, "c"]
    back = hdc.AssociativeMemory.from_state(json.loads(json.dumps(meta)), arrays)
    assert back.classes == am.classes and len(back) == 3 and "c" in back
    assert np.array_equal(back.prototypes, am.prototypes)
    q = hdc.random(20, 200, 9)
    assert back.predict(q) == am.predict(q)
    assert np.array_equal(back.tie, am.tie)
    back.add(0, vecs[0])  # the restored memory keeps learning
    am.add(0, vecs[0])
    assert np.array_equal(back.prototypes, am.prototypes)
    arrays["counts"][0, 0] += 1  # the saved arrays are copies
    assert not np.array_equal(arrays["counts"], back.counts)


def test_associative_memory_relabel_keeps_counts():
    am, _ = _small_memory()
    protos = am.prototypes.copy()
    am.relabel({3: 4, "c": 9})
    assert am.classes == [4, 0, 9] and am.index(9) == 2
    assert np.array_equal(am.prototypes, protos)
    with pytest.raises(KeyError, match="unknown class"):
        am.relabel({3: 1})
    with pytest.raises(ValueError, match="merge"):
        am.relabel({4: 0})
    with pytest.raises(KeyError, match="unknown class 7"):
        am.index(7)


@pytest.mark.parametrize("edit, key", [
    (lambda m, a: m.update(type="ItemMemory"), "type"),
    (lambda m, a: m.update(version=2), "version"),
    (lambda m, a: m.update(dim=-1), "dim"),
    (lambda m, a: m.update(dim=True), "dim"),
    (lambda m, a: m.update(classes=[1, 1, 2]), "classes"),
    (lambda m, a: m.update(classes=[1.5, 0, "c"]), "classes"),
    (lambda m, a: m.update(classes="abc"), "classes"),
    (lambda m, a: a.pop("tie"), "tie"),
    (lambda m, a: a.update(counts=a["counts"].astype(np.float64)), "counts"),
    (lambda m, a: a.update(counts=a["counts"][:, :-1]), "counts"),
    (lambda m, a: a.update(counts=-a["counts"]), "counts"),
    (lambda m, a: a.update(counts=a["counts"] + 10), "counts"),
    (lambda m, a: a.update(n_examples=-a["n_examples"]), "n_examples"),
    (lambda m, a: a.update(n_examples=a["n_examples"].tolist()), "n_examples"),
    (lambda m, a: a.update(tie=a["tie"] | np.uint64(1 << 63)), "tie"),
    (lambda m, a: a.update(tie=a["tie"].astype(np.int64)), "tie"),
])
def test_associative_memory_from_state_rejects_tampering(edit, key):
    from shared_control.errors import ModelFormatError

    meta, arrays = _small_memory()[0].to_state()
    edit(meta, arrays)
    with pytest.raises(ModelFormatError, match=key):
        hdc.AssociativeMemory.from_state(meta, arrays)


def test_associative_memory_to_state_refuses_unstorable_labels():
    am = hdc.AssociativeMemory(64, random_state=0)
    am.add(("a", 1), hdc.random(1, 64, 0))
    with pytest.raises(ValueError, match="cannot be saved"):
        am.to_state()
