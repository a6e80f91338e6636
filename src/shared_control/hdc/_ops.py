"""Functional operations on bit-packed binary hypervectors.

A hypervector of dimension ``dim`` (D) is stored in ``n_words(dim)`` little-endian ``uint64``
words; bit ``i`` lives in word ``i // 64`` at position ``i % 64``. When D is not a multiple of 64
the high bits of the last word are padding and stay zero through every operation. Batches have
shape ``(*, n_words)``.
"""

from __future__ import annotations

import numpy as np

from shared_control._numbers import check_number
from shared_control._rng import as_generator
from shared_control.hdc import _kernels

__all__ = [
    "bind",
    "bundle",
    "check_dim",
    "check_hv",
    "hamming",
    "n_words",
    "pack",
    "permute",
    "random",
    "similarity",
    "tail_mask",
    "unpack",
]


def check_dim(dim, name: str = "dim") -> int:
    """Validate a hypervector dimension (a positive integer) and return it as ``int``."""
    return check_number(dim, name, low=1, integer=True)


def n_words(dim: int) -> int:
    """Number of ``uint64`` words that hold ``dim`` bits."""
    return (check_dim(dim) + 63) // 64


def tail_mask(dim: int) -> np.uint64:
    """Mask of the valid bits of the last word of a ``dim``-bit hypervector."""
    r = check_dim(dim) % 64
    return np.uint64(0xFFFFFFFFFFFFFFFF) if r == 0 else np.uint64((1 << r) - 1)


def check_hv(x, name: str = "x", dim: int | None = None, min_ndim: int = 1) -> np.ndarray:
    """Check that ``x`` is a bit-packed hypervector array and return it.

    Raises
    ------
    ValueError
        Naming ``name`` when ``x`` is not a ``uint64`` array with at least ``min_ndim`` axes, or
        when its last axis does not hold ``dim`` bits.
    """
    if not isinstance(x, np.ndarray):
        raise ValueError(f"{name} must be a numpy uint64 array, got {type(x).__name__}")
    if x.dtype != np.uint64:
        raise ValueError(f"{name} must have dtype uint64 (bit-packed), got {x.dtype}")
    if x.ndim < min_ndim:
        raise ValueError(f"{name} must have at least {min_ndim} axis(es), got shape {x.shape}")
    if dim is not None and x.shape[-1] != n_words(dim):
        raise ValueError(
            f"{name} has {x.shape[-1]} words per vector, but dim={dim} needs {n_words(dim)}"
        )
    return x


def _same_words(a: np.ndarray, b: np.ndarray, na: str, nb: str) -> None:
    if a.shape[-1] != b.shape[-1]:
        raise ValueError(
            f"dimension mismatch: {na} has {a.shape[-1]} words per vector, {nb} has {b.shape[-1]}"
        )


def random(n: int, dim: int, rng=None) -> np.ndarray:
    """Draw ``n`` independent uniformly random hypervectors.

    Parameters
    ----------
    n : int
        Number of vectors.
    dim : int
        Dimension D in bits.
    rng : None, int, Generator or RandomState
        Source of randomness (seeded for reproducibility).

    Returns
    -------
    (n, n_words) uint64
    """
    n = check_number(n, "n", low=0, integer=True)
    dim = check_dim(dim)
    gen = as_generator(rng)
    out = gen.integers(0, np.iinfo(np.uint64).max, size=(n, n_words(dim)), dtype=np.uint64,
                       endpoint=True)
    out[:, -1] &= tail_mask(dim)
    return out


def pack(bits, axis: int = -1) -> np.ndarray:
    """Pack an array of 0/1 values of shape ``(*, D)`` into ``(*, n_words)`` uint64 words."""
    b = np.asarray(bits)
    if b.ndim < 1 or b.shape[axis] < 1:
        raise ValueError(f"bits must have at least one bit along axis {axis}, got {b.shape}")
    if b.dtype != np.bool_:
        if not (np.issubdtype(b.dtype, np.integer) or np.issubdtype(b.dtype, np.floating)):
            raise ValueError(f"bits must be boolean or 0/1 numbers, got dtype {b.dtype}")
        if not np.all((b == 0) | (b == 1)):
            raise ValueError("bits must contain only 0 and 1")
    b = np.moveaxis(b.astype(np.uint8), axis, -1)
    dim = b.shape[-1]
    nw = n_words(dim)
    padded = np.zeros((*b.shape[:-1], nw * 64), dtype=np.uint8)
    padded[..., :dim] = b
    by = np.packbits(padded, axis=-1, bitorder="little")
    return np.ascontiguousarray(by).view("<u8").astype(np.uint64, copy=False)


def unpack(x, dim: int) -> np.ndarray:
    """Unpack ``(*, n_words)`` uint64 words into ``(*, dim)`` uint8 bits."""
    dim = check_dim(dim)
    x = check_hv(x, "x", dim)
    by = np.ascontiguousarray(x.astype("<u8", copy=False)).view(np.uint8)
    return np.unpackbits(by, axis=-1, bitorder="little")[..., :dim]


def bind(a, b) -> np.ndarray:
    """Bind two hypervectors (or broadcastable batches) by XOR. Self-inverse and commutative."""
    check_hv(a, "a")
    check_hv(b, "b")
    _same_words(a, b, "a", "b")
    return np.bitwise_xor(a, b)


def bundle(vectors, rng=None) -> np.ndarray:
    """Bitwise majority of ``vectors`` over axis 0.

    Parameters
    ----------
    vectors : (n, *, n_words) uint64
        The vectors to bundle (``n >= 1``).
    rng : None, int, Generator or RandomState
        With an even ``n`` a bit whose count is exactly n / 2 takes the bit of a random tie
        vector drawn from ``rng`` (``None`` means the fixed seed 0, so results stay reproducible
        and ties never lean toward 0). Padding bits stay zero: their count is always 0.

    Returns
    -------
    (*, n_words) uint64
    """
    v = check_hv(vectors, "vectors", min_ndim=2)
    n = v.shape[0]
    if n == 0:
        raise ValueError("vectors is empty: cannot bundle zero hypervectors")
    rest = v.shape[1:-1]
    nw = v.shape[-1]
    x = np.ascontiguousarray(v.reshape(n, -1, nw))
    m = x.shape[1]
    out = np.empty((m, nw), dtype=np.uint64)
    even = n % 2 == 0
    if even:
        gen = as_generator(0 if rng is None else rng)
        tie = gen.integers(0, np.iinfo(np.uint64).max, size=nw, dtype=np.uint64, endpoint=True)
    else:
        tie = np.zeros(nw, dtype=np.uint64)
    _kernels.majority_3d(x, tie, even, out)
    return out.reshape(*rest, nw)


def permute(v, shifts: int = 1, *, dim: int) -> np.ndarray:
    """Cyclically rotate hypervectors by ``shifts`` bit positions over exactly ``dim`` bits.

    Bit ``j`` of the result is bit ``(j - shifts) mod dim`` of ``v``; ``shifts`` may be negative.
    ``dim`` is required because the padding of the last word is not part of the rotation.
    """
    dim = check_dim(dim)
    v = check_hv(v, "v", dim)
    shifts = check_number(shifts, "shifts", integer=True)
    flat = np.ascontiguousarray(v.reshape(-1, v.shape[-1]))
    out = np.empty_like(flat)
    _kernels.rotate_2d(flat, shifts % dim, dim, out)
    return out.reshape(v.shape)


def hamming(a, b) -> np.ndarray:
    """Hamming distance (number of differing bits) between broadcastable batches ``a`` and ``b``."""
    check_hv(a, "a")
    check_hv(b, "b")
    _same_words(a, b, "a", "b")
    return np.bitwise_count(np.bitwise_xor(a, b)).sum(axis=-1, dtype=np.int64)


def similarity(query, memory, dim: int) -> np.ndarray:
    """Normalised Hamming similarity ``1 - hamming / dim`` of queries against a memory.

    Parameters
    ----------
    query : (*, n_words) uint64
    memory : (n, n_words) uint64
    dim : int
        Dimension D in bits.

    Returns
    -------
    (*, n) float64
        1 for identical vectors, about 0.5 for unrelated random ones.
    """
    dim = check_dim(dim)
    q = check_hv(query, "query", dim)
    mem = check_hv(memory, "memory", dim)
    if mem.ndim != 2:
        raise ValueError(f"memory must have shape (n, n_words), got {mem.shape}")
    flat = np.ascontiguousarray(q.reshape(-1, q.shape[-1]))
    dist = np.empty((flat.shape[0], mem.shape[0]), dtype=np.int64)
    _kernels.hamming_2d(flat, np.ascontiguousarray(mem), dist)
    return (1.0 - dist / dim).reshape(*q.shape[:-1], mem.shape[0])
