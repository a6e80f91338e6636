"""The ROB0142's side of the posture truth: calibrated finger ranges and the mapping between the
normalised flexion of :mod:`shared_control.data` and servo angles.

The hand has one servo per digit (thumb, index, middle, ring, little: the order of
:data:`shared_control.data.FINGERS`) and no wrist.  A digit's normalised flexion ``f`` (0 open ..
1 closed) becomes ``min + f * (max - min)`` degrees of its calibrated safe range, so a posture
uses each finger's whole travel and recalibrating the limits in the sketch needs no change here.
Angles are degrees of flexion, the unit of the serial protocol (0 = straight, 180 = curled).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from shared_control._numbers import check_number
from shared_control.hardware._protocol import N_FINGERS

__all__ = [
    "DEFAULT_LIMITS",
    "RELAX_ANGLES",
    "angles_to_flexion",
    "flexion_to_angles",
]

DEFAULT_LIMITS: tuple[tuple[int, int], ...] = ((5, 150), (5, 170), (5, 170), (5, 170), (5, 170))
"""(min, max) flexion per finger in degrees; must equal ``CONFIG`` in rob0142.ino."""

RELAX_ANGLES: tuple[int, int, int, int, int] = (15, 20, 20, 20, 20)
"""Posture on boot and on the watchdog timeout; must equal ``relax_deg`` in rob0142.ino."""


def _check_limits(limits: Sequence[tuple[int, int]]) -> None:
    if len(limits) != N_FINGERS:
        raise ValueError(f"need {N_FINGERS} (min, max) limits, got {len(limits)}")


def flexion_to_angles(
    flexion: Sequence[float], limits: Sequence[tuple[int, int]] = DEFAULT_LIMITS
) -> tuple[int, ...]:
    """Servo angles (integer degrees) for five normalised flexions.

    Parameters
    ----------
    flexion : sequence of float
        Thumb to little, each 0 (straight) .. 1 (fully curled).
    limits : sequence of (int, int)
        Each finger's calibrated (min, max) flexion in degrees, as the hand reports them.

    Raises
    ------
    ValueError
        When there are not five flexions in 0..1, or not five limits.
    """
    _check_limits(limits)
    values = tuple(flexion)
    if len(values) != N_FINGERS:
        raise ValueError(f"need {N_FINGERS} flexions (thumb..little), got {len(values)}")
    out = []
    for i, (f, (lo, hi)) in enumerate(zip(values, limits, strict=True)):
        f = check_number(f, f"flexion {i}", low=0.0, high=1.0)
        out.append(math.floor(lo + f * (hi - lo) + 0.5))  # round half up, as C would
    return tuple(out)


def angles_to_flexion(
    angles: Sequence[int], limits: Sequence[tuple[int, int]] = DEFAULT_LIMITS
) -> tuple[float, ...]:
    """Normalised flexions (0..1) of five servo angles; angles outside a range are clipped."""
    _check_limits(limits)
    out = []
    for a, (lo, hi) in zip(angles, limits, strict=True):
        out.append(0.0 if hi <= lo else min(1.0, max(0.0, (a - lo) / (hi - lo))))
    return tuple(out)
