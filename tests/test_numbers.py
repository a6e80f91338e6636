"""The one numeric parameter check (``shared_control._numbers.check_number``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared_control._numbers import check_number


@pytest.mark.parametrize("value", [True, False, "1", None, [1], float("nan"), math.inf,
                                   -math.inf, 1 + 2j])
def test_what_is_not_a_finite_number_is_refused_by_name(value):
    with pytest.raises(ValueError, match=r"^weight must be a number in \[0, 1\], got "):
        check_number(value, "weight", low=0.0, high=1.0)


def test_bounds_open_and_closed():
    assert check_number(0.0, "w", low=0.0, high=1.0) == 0.0
    assert check_number(np.float32(0.5), "w", low=0.0, high=1.0) == 0.5
    with pytest.raises(ValueError, match=r"w must be a number in \(0, 1\), got 0"):
        check_number(0, "w", low=0.0, high=1.0, low_open=True, high_open=True)
    with pytest.raises(ValueError, match=r"in \(0, 1\)"):
        check_number(1.0, "w", low=0.0, high=1.0, low_open=True, high_open=True)
    with pytest.raises(ValueError, match=r"w must be a number in \(-inf, 2\]"):
        check_number(3, "w", high=2)
    assert check_number(-1e300, "w") == -1e300


def test_integers():
    assert check_number(np.int64(3), "n", low=1, high=5, integer=True) == 3
    assert isinstance(check_number(np.int64(3), "n", low=1, integer=True), int)
    for bad in (2.0, 2.5, True, 0, 6):
        with pytest.raises(ValueError, match=r"n must be an integer in \[1, 5\]"):
            check_number(bad, "n", low=1, high=5, integer=True)
