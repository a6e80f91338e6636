"""Recall layer: HDC program vectors that map (ADL, sub-task, force state) to an actuation.

:class:`ReactiveRecall` stores a profile's actuation map (the paper's Eq. 1 and Fig. 2);
:mod:`shared_control.recall.capacity` holds the analytical capacity model (Fig. 5).
"""

from shared_control.recall import capacity
from shared_control.recall._recall import VARIANTS, ReactiveRecall

__all__ = ["VARIANTS", "ReactiveRecall", "capacity"]
