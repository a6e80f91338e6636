"""The one check of a numeric parameter: every layer validates its numbers through it."""

from __future__ import annotations

import math
from numbers import Integral, Real

__all__ = ["check_number"]


def _bound(x: float) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def check_number(value, name: str, *, low: float | None = None, high: float | None = None,
                 low_open: bool = False, high_open: bool = False,
                 integer: bool = False) -> float | int:
    """``value`` as a finite number within its range, or a ValueError that names it.

    Parameters
    ----------
    value : object
        The parameter as given. ``bool`` is refused (it is an ``int`` to Python, never a
        number to a user), so are NaN, infinities, strings and anything not ``Real``.
    name : str
        The parameter's name, for the message.
    low, high : float, optional
        The range; None leaves that side open-ended.
    low_open, high_open : bool
        Exclude ``low`` / ``high`` themselves.
    integer : bool
        Require an integer (``numbers.Integral``, numpy's included); returned as ``int``.

    Returns
    -------
    float or int
        The value, as ``int`` with ``integer`` and as ``float`` otherwise.

    Raises
    ------
    ValueError
        ``"{name} must be a number in [low, high], got value"`` (an integer, with
        ``integer``; brackets after ``low_open`` / ``high_open``).
    """
    kind = "an integer" if integer else "a number"
    if low is None and high is None:
        where = ""
    else:
        lo = "(-inf" if low is None else ("(" if low_open else "[") + _bound(low)
        hi = "inf)" if high is None else _bound(high) + (")" if high_open else "]")
        where = f" in {lo}, {hi}"
    bad = ValueError(f"{name} must be {kind}{where}, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, Integral if integer else Real):
        raise bad
    v = int(value) if integer else float(value)
    if not integer and not math.isfinite(v):
        raise bad
    if low is not None and (v < low or (low_open and v == low)):
        raise bad
    if high is not None and (v > high or (high_open and v == high)):
        raise bad
    return v
