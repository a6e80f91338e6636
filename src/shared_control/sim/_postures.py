"""The posture truth on the Shadow hand: normalised postures mapped to the 21 joint targets.

The actuations themselves are defined once, in :mod:`shared_control.data` (``HandPosture``,
``PostureTable``, ``resolve_postures``): five digit flexions, thumb opposition, finger spread,
wrist flexion and deviation, forearm rotation, and the meaning of ``hold``, ``tighten_grip`` and
``release``. This module only maps a posture to the joints of the simulated hand
(:func:`shadow_targets`); fields a posture leaves unset map to no joint, so finger grips keep the
wrist and wrist motions keep the fingers.

Joint names follow the Shadow hand: ``J3`` abduction, ``J2`` knuckle (MCP) flexion, ``J1``
middle+distal flexion (the distal joint is coupled by a tendon), ``LFJ4`` little-finger
metacarpal cupping, ``THJ4`` thumb base rotation (opposition), ``THJ3`` thumb flexion toward
the palm, ``THJ2``/``THJ1`` thumb middle joints, ``THJ0`` thumb tip flexion, ``WRJ1``
radial/ulnar deviation, ``WRJ0`` wrist flexion/extension, plus the forearm roll ``ROLL``.

The mapping (its constants reproduce, to within 0.2 rad, the joint targets the grasps were tuned
with and from which the default posture table was derived; checked by the grasps of every
object in ``tests/sim``):

* a finger of flexion ``x``: ``J2 + J1 = 2 x (pi / 2)``, shared equally up to 1 rad each
  (``1 + 0.1 (1 - o)`` rad for a thumb of opposition ``o`` below 1: a hook curls more at the
  middle joints), then the knuckle ``J2`` up to 1.5 rad, then the middle joint ``J1`` again;
  the little finger also cups toward an opposed thumb
  (``LFJ4 = 2.2 o x (1 - x)`` rad for opposition ``o > 0``, none once folded, ``x >= 0.9``);
* the thumb of flexion ``t``: ``THJ3`` takes ``min(1, 1.1 sqrt(t))`` of its range (the base
  leads), the tip ``THJ0`` the rest of ``2 t``; ``THJ2`` follows with ``0.3 t`` rad; ``THJ1``
  wraps over an index of flexion ``i`` past half (``1.2 (i - 0.45) min(1, 2 t)`` rad, power
  and key grips) and stays straight for tip-to-tip grips; opposition ``o`` turns ``THJ4`` by
  ``o`` of its range on that side;
* spread ``s`` abducts the index (``FFJ3 = -0.4 s``), ring (``0.2 s``) and little finger
  (``0.4 s``) away from the middle finger;
* wrist flexion, deviation and forearm rotation are fractions of ``WRJ0``, ``WRJ1`` and
  ``ROLL``'s range on that side of neutral (flexion is negative ``WRJ0``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

from shared_control.data import DEFAULT_POSTURES, HandPosture, PostureTable, resolve_postures

__all__ = [
    "ACTUATOR_NAMES",
    "FINGER_ACTUATORS",
    "JOINT_RANGES",
    "POSTURES",
    "POSTURE_DOCS",
    "RAMP_S",
    "ROLL",
    "WRIST_ACTUATORS",
    "posture_table",
    "shadow_targets",
]

#: Name of the forearm roll actuator added to the hand (pronation < 0 < supination).
ROLL = "ROLL"

#: The 21 prosthesis actuators in action order: the Shadow hand's 20, then the forearm roll.
ACTUATOR_NAMES: tuple[str, ...] = (
    "WRJ1", "WRJ0",
    "FFJ3", "FFJ2", "FFJ1",
    "MFJ3", "MFJ2", "MFJ1",
    "RFJ3", "RFJ2", "RFJ1",
    "LFJ4", "LFJ3", "LFJ2", "LFJ1",
    "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
    ROLL,
)  # fmt: skip

WRIST_ACTUATORS: tuple[str, ...] = ("WRJ1", "WRJ0", ROLL)
FINGER_ACTUATORS: tuple[str, ...] = tuple(a for a in ACTUATOR_NAMES if a not in WRIST_ACTUATORS)

#: Control range (rad) of each actuator, as in the hand model (and the roll hinge we add).
JOINT_RANGES: Mapping[str, tuple[float, float]] = MappingProxyType({
    "WRJ1": (-0.489, 0.14), "WRJ0": (-0.698, 0.489),
    **{f"{f}J3": (-0.349, 0.349) for f in ("FF", "MF", "RF", "LF")},
    **{f"{f}J{j}": (0.0, 1.571) for f in ("FF", "MF", "RF", "LF") for j in (2, 1)},
    "LFJ4": (0.0, 0.785), "THJ4": (-1.047, 1.047), "THJ3": (0.0, 1.222),
    "THJ2": (-0.209, 0.209), "THJ1": (-0.524, 0.524), "THJ0": (-1.571, 0.0),
    ROLL: (-1.6, 1.6),
})  # fmt: skip

#: Seconds of simulated time over which targets move to a new posture.
RAMP_S = 0.3

_HALF_PI = math.pi / 2
#: Knuckle flexion of a fully folded finger (rad): a little short of the joint's 90 degrees,
#: so that the folded fingers of a pinch leave the thumb's path free.
_KNUCKLE_MAX = 1.5
#: Middle-joint flexion (rad) up to which knuckle and middle joint flex together; past it the
#: knuckle closes on (a power or hook grip wraps with the knuckles).
_MIDDLE_LEAD = 1.0
_DIGITS = {"index": "FF", "middle": "MF", "ring": "RF", "little": "LF"}
_SPREAD = {"FFJ3": -0.4, "RFJ3": 0.2, "LFJ3": 0.4, "MFJ3": 0.0}


def _signed(value: float, joint: str, sign: float = 1.0) -> float:
    """A signed fraction of ``joint``'s range on that side of neutral (``sign`` flips it)."""
    lo, hi = JOINT_RANGES[joint]
    v = sign * value
    return v * hi if v >= 0 else -v * lo


def shadow_targets(posture: HandPosture) -> dict[str, float]:
    """Joint targets (rad) of the Shadow hand for the fields ``posture`` sets.

    Parameters
    ----------
    posture : HandPosture
        Normalised posture (see :mod:`shared_control.data`); unset fields map to no joint.

    Returns
    -------
    dict
        Actuator name -> target (rad), within :data:`JOINT_RANGES`.
    """
    out: dict[str, float] = {}
    opp = posture.thumb_opposition
    # Without an opposed thumb the fingers hook, curling more at the middle joints.
    lead = _MIDDLE_LEAD + 0.1 * (1.0 - max(0.0, opp if opp is not None else 1.0))
    for digit, prefix in _DIGITS.items():
        x = getattr(posture, digit)
        if x is None:
            continue
        # The middle joint leads up to MIDDLE_LEAD, the knuckle takes the rest up to
        # KNUCKLE_MAX, then the middle joint again.
        total = 2 * x * _HALF_PI
        j1 = min(lead, total / 2)
        j2 = min(_KNUCKLE_MAX, total - j1)
        out[f"{prefix}J2"] = j2
        out[f"{prefix}J1"] = min(_HALF_PI, total - j2)
    if posture.little is not None and opp is not None:
        # The little finger cups toward an opposed thumb, most when half flexed (around an
        # object); not when straight or folded into the palm.
        x = posture.little
        out["LFJ4"] = 2.2 * max(0.0, opp) * x * (1.0 - x) if x < 0.9 else 0.0
    t = posture.thumb
    if t is not None:
        base = min(1.0, 1.1 * math.sqrt(t))
        out["THJ3"] = base * JOINT_RANGES["THJ3"][1]
        out["THJ0"] = -min(1.0, max(0.0, 2 * t - base)) * -JOINT_RANGES["THJ0"][0]
        out["THJ2"] = min(0.3 * t, JOINT_RANGES["THJ2"][1])
        if posture.index is not None:
            # A flexed thumb wraps over an index that curls past half (power, key grip); it
            # stays straight for tip-to-tip grips and when the thumb itself is straight.
            out["THJ1"] = 1.2 * max(0.0, posture.index - 0.45) * min(1.0, 2 * t)
    if opp is not None:
        out["THJ4"] = _signed(opp, "THJ4")
    if posture.spread is not None:
        for joint, k in _SPREAD.items():
            out[joint] = k * posture.spread
    if posture.wrist_flexion is not None:
        out["WRJ0"] = _signed(posture.wrist_flexion, "WRJ0", -1.0)
    if posture.wrist_deviation is not None:
        out["WRJ1"] = _signed(posture.wrist_deviation, "WRJ1")
    if posture.forearm_rotation is not None:
        out[ROLL] = _signed(posture.forearm_rotation, ROLL)
    return {j: max(JOINT_RANGES[j][0], min(JOINT_RANGES[j][1], v)) for j, v in out.items()}


def posture_table(postures: PostureTable | Mapping | None = None) -> PostureTable:
    """The posture table of an environment: the defaults, or ``postures`` (a table, or user
    overrides for :func:`shared_control.data.resolve_postures`)."""
    if isinstance(postures, PostureTable):
        return postures
    return resolve_postures(overrides=postures)


_DEFAULT_TABLE = posture_table()

#: Joint targets (rad) of each default posture (relative actuations are not postures).
POSTURES: Mapping[str, Mapping[str, float]] = MappingProxyType({
    name: MappingProxyType(shadow_targets(p))
    for name, p in DEFAULT_POSTURES.items() if isinstance(p, HandPosture)
})
#: One sentence per actuation of the default table.
POSTURE_DOCS: Mapping[str, str] = MappingProxyType(
    {name: _DEFAULT_TABLE.description(name) for name in _DEFAULT_TABLE})
