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
