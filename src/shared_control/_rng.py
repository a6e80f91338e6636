"""Random-state helpers: every random choice in the project goes through these."""

from __future__ import annotations

import hashlib
from numbers import Integral

import numpy as np
from sklearn.utils import check_random_state

__all__ = ["as_generator", "name_seed"]


def as_generator(random_state=None) -> np.random.Generator:
    """Return a ``numpy.random.Generator`` for ``random_state``.

    Parameters
    ----------
    random_state : None, int, numpy.random.Generator or numpy.random.RandomState
        ``None`` draws fresh entropy; an int seeds a new generator; a ``Generator`` is used as is;
        a ``RandomState`` (scikit-learn's convention) seeds a generator from one draw of it.
    """
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None or isinstance(random_state, Integral | np.integer):
        return np.random.default_rng(None if random_state is None else int(random_state))
    rs = check_random_state(random_state)
    return np.random.default_rng(int(rs.randint(0, 2**31 - 1)))


def name_seed(base: int, name: str) -> np.random.SeedSequence:
    """A seed sequence for the symbol ``name`` under the integer seed ``base``.

    Each name gets its own stream, so adding a symbol to a memory leaves the others unchanged.
    """
    digest = hashlib.blake2b(name.encode("utf-8"), digest_size=16).digest()
    words = [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]
    return np.random.SeedSequence([int(base) & 0xFFFFFFFF, (int(base) >> 32) & 0xFFFFFFFF, *words])
