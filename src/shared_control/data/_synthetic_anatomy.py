"""Forearm anatomy of the synthetic twin: electrode grid, muscle synergies, postural muscles.

The flexible array wraps around the forearm like the 16 x 4 array of the paper's group
(``../shared/data/flexemg/arraymap.mat``): electrode ``k`` sits in column ``k // 4`` around the
circumference (16 columns span the full circumference, 1.5 cm apart) and row ``k % 4`` along the
forearm (1.5 cm apart, from 3 cm distal of the elbow crease). With 59 channels 15 columns are
used. Every muscle source is a Gaussian blob on that cylinder (volume conduction makes the surface
map of a muscle smooth); a synergy or postural component is a weighted sum of a few blobs.

Angles are in radians around the forearm (0 = dorsal midline, pi/2 = ulnar border, pi = volar
midline, 3 pi/2 = radial border); axial positions are in centimetres from the elbow crease.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "N_POSTURAL",
    "N_SOURCES",
    "N_SYNERGIES",
    "SOURCE_NAMES",
    "SYNERGY_NAMES",
    "electrode_positions",
    "source_maps",
]

#: Phasic synergies, driven by the sub-tasks (hand and wrist actions).
SYNERGY_NAMES = ("grip", "open", "pinch", "wrist", "pronate", "supinate")
#: Tonic postural components, driven by the arm posture (elbow flexion, hand weight).
POSTURAL_NAMES = ("brachioradialis", "wrist_ext_tonic", "wrist_flex_tonic")
SOURCE_NAMES = SYNERGY_NAMES + POSTURAL_NAMES
N_SYNERGIES = len(SYNERGY_NAMES)
N_POSTURAL = len(POSTURAL_NAMES)
N_SOURCES = len(SOURCE_NAMES)

_COLUMN_STEP_RAD = 2.0 * np.pi / 16.0
_ROW_STEP_CM = 1.5
_FIRST_ROW_CM = 3.0

# (angle rad, axial cm, angular width rad, axial width cm, weight) per blob; approximate
# anatomical sites of the muscles that carry each component.
_BLOBS: dict[str, tuple[tuple[float, float, float, float, float], ...]] = {
    # finger flexors (FDS/FDP), volar-ulnar, plus a little extensor co-contraction
    "grip": ((2.7, 6.0, 0.60, 3.0, 1.0), (0.6, 4.5, 0.50, 2.5, 0.30)),
    # extensor digitorum, dorsal
    "open": ((0.15, 5.0, 0.50, 3.0, 1.0),),
    # FPL (volar-radial, distal), APL/EPB (dorsal-radial, distal), index part of FDS
    "pinch": ((3.8, 8.0, 0.45, 2.0, 0.9), (5.4, 8.5, 0.40, 2.0, 0.6), (3.0, 7.0, 0.40, 2.0, 0.5)),
    # wrist movers: FCR, FCU, ECRL/ECRB, ECU
    "wrist": (
        (3.5, 3.5, 0.45, 2.5, 0.6),
        (2.2, 4.0, 0.45, 2.5, 0.6),
        (5.3, 3.5, 0.45, 2.5, 0.8),
        (0.9, 4.5, 0.45, 2.5, 0.5),
    ),
    # pronator teres (proximal volar-radial), pronator quadratus (distal, weak on the array)
    "pronate": ((3.9, 1.5, 0.60, 2.0, 1.0), (3.1, 11.0, 0.60, 2.0, 0.3)),
    # supinator (proximal dorsal-radial)
    "supinate": ((5.8, 1.5, 0.60, 2.0, 1.0),),
    # elbow flexor lying on the radial border of the forearm
    "brachioradialis": ((4.6, 2.5, 0.50, 3.0, 1.0),),
    # tonic wrist extension / flexion holding the hand against gravity
    "wrist_ext_tonic": ((5.1, 2.5, 0.55, 2.5, 0.8), (1.0, 1.0, 0.50, 2.0, 0.5)),
    "wrist_flex_tonic": ((2.4, 1.5, 0.55, 2.5, 0.8), (3.4, 3.0, 0.50, 2.0, 0.4)),
}


def electrode_positions(n_channels: int) -> tuple[np.ndarray, np.ndarray]:
    """Angle (rad) and axial position (cm) of each electrode of an ``n_channels`` array."""
    k = np.arange(n_channels)
    angle = (k // 4) * _COLUMN_STEP_RAD
    axial = _FIRST_ROW_CM + (k % 4) * _ROW_STEP_CM
    return angle, axial


def source_maps(
    n_channels: int, angle_shift_rad: float = 0.0, axial_shift_cm: float = 0.0
) -> np.ndarray:
    """Surface maps of every source, ``(N_SOURCES, n_channels)``, peak about 1.

    ``angle_shift_rad`` and ``axial_shift_cm`` move the array relative to the muscles (how a
    subject dons it), which is the same as moving every blob by the opposite amount.
    """
    angle, axial = electrode_positions(n_channels)
    angle = angle + angle_shift_rad
    axial = axial + axial_shift_cm
    maps = np.zeros((N_SOURCES, n_channels))
    for i, name in enumerate(SOURCE_NAMES):
        for a0, z0, sa, sz, w in _BLOBS[name]:
            # periodic angular distance on the forearm's circumference
            da = np.angle(np.exp(1j * (angle - a0)))
            maps[i] += w * np.exp(-0.5 * (da / sa) ** 2 - 0.5 * ((axial - z0) / sz) ** 2)
    return maps
