"""Properties of the bit-packed HDC operations."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared_control import hdc

dims = st.sampled_from([1, 7, 63, 64, 65, 127, 200, 1000, 1024, 10_000])
seeds = st.integers(0, 2**32 - 1)


def padding_ok(v, dim):
    return not np.any(v[..., -1] & ~hdc.tail_mask(dim))


@settings(max_examples=40, deadline=None)
@given(dim=dims, seed=seeds)
def test_bind_self_inverse_and_commutative(dim, seed):
    a, b = hdc.random(2, dim, seed)
    assert np.array_equal(hdc.bind(hdc.bind(a, b), b), a)
    assert np.array_equal(hdc.bind(a, b), hdc.bind(b, a))
    assert padding_ok(hdc.bind(a, b), dim)


@settings(max_examples=40, deadline=None)
@given(dim=dims, seed=seeds, k=st.integers(-30_000, 30_000))
def test_permute_identity_and_inverse(dim, seed, k):
    v = hdc.random(3, dim, seed)
    assert np.array_equal(hdc.permute(v, dim, dim=dim), v)
    back = hdc.permute(hdc.permute(v, k, dim=dim), -k, dim=dim)
    assert np.array_equal(back, v)
    assert padding_ok(hdc.permute(v, k, dim=dim), dim)


@settings(max_examples=30, deadline=None)
@given(dim=dims, seed=seeds, k=st.integers(-500, 500))
def test_permute_matches_bit_roll(dim, seed, k):
    v = hdc.random(2, dim, seed)
    expected = np.roll(hdc.unpack(v, dim), k, axis=-1)
    assert np.array_equal(hdc.unpack(hdc.permute(v, k, dim=dim), dim), expected)


@settings(max_examples=30, deadline=None)
@given(dim=dims, seed=seeds)
def test_pack_unpack_round_trip(dim, seed):
    bits = np.random.default_rng(seed).integers(0, 2, size=(4, dim))
    v = hdc.pack(bits)
    assert v.shape == (4, hdc.n_words(dim))
    assert np.array_equal(hdc.unpack(v, dim), bits)
    assert padding_ok(v, dim)


@settings(max_examples=20, deadline=None)
@given(seed=seeds, dim=st.sampled_from([1024, 4096, 10_000]))
def test_random_vectors_are_quasi_orthogonal(seed, dim):
    v = hdc.random(20, dim, seed)
    sims = hdc.similarity(v, v, dim)
    off = sims[~np.eye(20, dtype=bool)]
    assert np.all(np.abs(off - 0.5) <= 5 / (2 * math.sqrt(dim)))
    assert np.allclose(np.diag(sims), 1.0)


@settings(max_examples=20, deadline=None)
@given(seed=seeds, n=st.integers(1, 41))
def test_bundle_is_bitwise_majority(seed, n):
    dim = 333
    v = hdc.random(n, dim, seed)
    counts = hdc.unpack(v, dim).sum(axis=0).astype(int)
    out = hdc.unpack(hdc.bundle(v, rng=seed), dim).astype(bool)
    assert np.all(out[2 * counts > n])
    assert not np.any(out[2 * counts < n])
    assert padding_ok(hdc.bundle(v, rng=seed), dim)


def test_bundle_ties_follow_a_seeded_random_vector_not_zero():
    dim = 10_000
    a = hdc.random(1, dim, 1)[0]
    b = ~a & np.uint64(0xFFFFFFFFFFFFFFFF)
    b[-1] &= hdc.tail_mask(dim)
    pair = np.stack([a, b])  # every bit is a tie
    out1 = hdc.bundle(pair, rng=7)
    out2 = hdc.bundle(pair, rng=7)
    assert np.array_equal(out1, out2)
    frac = hdc.unpack(out1, dim).mean()
    assert 0.45 < frac < 0.55  # not all zeros (toward 0) nor all ones
    assert not np.array_equal(out1, hdc.bundle(pair, rng=8))


@pytest.mark.parametrize("n", [5, 21, 59, 201])
def test_bundle_keeps_items_at_expected_similarity(n):
    dim = 10_000
    v = hdc.random(n, dim, n)
    s = hdc.similarity(v, hdc.bundle(v)[None, :], dim)[:, 0]
    # per-bit agreement of an item with the majority of n (odd) random items
    m = n if n % 2 else n + 1
    p = 0.5 + math.comb(m - 1, (m - 1) // 2) / 2**m
    approx = 0.5 + 1 / math.sqrt(2 * math.pi * n)
    assert abs(p - approx) < 0.02
    sd = math.sqrt(p * (1 - p) / dim)
    assert abs(s.mean() - p) < 5 * sd / math.sqrt(n) + 0.002
    assert np.all(np.abs(s - p) < 6 * sd)


def test_bundle_batches_over_trailing_axes():
    dim = 500
    v = hdc.random(15, dim, 3).reshape(5, 3, -1)
    out = hdc.bundle(v)
    assert out.shape == (3, hdc.n_words(dim))
    for j in range(3):
        assert np.array_equal(out[j], hdc.bundle(v[:, j]))


def test_hamming_and_similarity_shapes():
    dim = 100
    q = hdc.random(4, dim, 0).reshape(2, 2, -1)
    mem = hdc.random(6, dim, 1)
    s = hdc.similarity(q, mem, dim)
    assert s.shape == (2, 2, 6)
    h = hdc.hamming(q[..., None, :], mem)
    assert np.allclose(s, 1 - h / dim)


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: hdc.bind(np.zeros(3, np.int64), np.zeros(3, np.uint64)), "a"),
        (lambda: hdc.bind(np.zeros(3, np.uint64), np.zeros(4, np.uint64)), "dimension mismatch"),
        (lambda: hdc.bundle(np.zeros((0, 3), np.uint64)), "empty"),
        (lambda: hdc.bundle(np.zeros(3, np.uint64)), "vectors"),
        (lambda: hdc.similarity(np.zeros(2, np.uint64), np.zeros((3, 3), np.uint64), 128),
         "memory"),
        (lambda: hdc.permute(np.zeros(2, np.uint64), 1, dim=64), "v"),
        (lambda: hdc.random(2, 0), "dim"),
        (lambda: hdc.random(-1, 10), "n"),
        (lambda: hdc.pack(np.array([0, 2, 1])), "0 and 1"),
        (lambda: hdc.unpack(np.zeros(2, np.float64), 64), "uint64"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(call, needle):
    with pytest.raises(ValueError, match=needle):
        call()
