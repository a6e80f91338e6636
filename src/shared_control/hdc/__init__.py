"""Bit-packed binary hypervectors (binary spatter codes) for hyperdimensional computing.

Vectors are ``uint64`` numpy arrays of shape ``(*, n_words)`` holding D bits each; see
:mod:`shared_control.hdc._ops` for the bit layout. ``compare_planes`` is the bit-sliced
threshold kernel (numba) that the recognition encoders build their majorities on.
"""

from shared_control.hdc._kernels import compare_planes
from shared_control.hdc._memory import AssociativeMemory, ItemMemory, LevelMemory
from shared_control.hdc._ops import (
    bind,
    bundle,
    check_hv,
    hamming,
    n_words,
    pack,
    permute,
    random,
    similarity,
    tail_mask,
    unpack,
)

__all__ = [
    "AssociativeMemory", "ItemMemory", "LevelMemory", "bind", "bundle", "check_hv",
    "compare_planes", "hamming", "n_words", "pack", "permute", "random", "similarity",
    "tail_mask", "unpack",
]  # fmt: skip
