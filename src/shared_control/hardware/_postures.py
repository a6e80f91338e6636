"""Finger postures of the ROB0142 hand for the paper's 19 actuations.

Angles are degrees of flexion per finger in the order :data:`FINGERS` (0 = straight/open,
180 = fully curled), the unit of the serial protocol.  The hand clamps each finger to its safe
range (:data:`DEFAULT_LIMITS`), so a posture may ask for 0 or 180 and get the nearest safe angle.

Three actuations are behaviours rather than fixed postures:

- ``HOLD``: keep the current targets (``hold`` and the four wrist motions, because the ROB0142
  has no wrist servo: a wrist flex/extend/pronate/supinate leaves the fingers as they are);
- ``TIGHTEN``: close the fingers that take part in the current grip a few more degrees.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from shared_control.errors import UnknownLabelError
from shared_control.hardware._protocol import ANGLE_MAX, N_FINGERS

__all__ = [
    "DEFAULT_LIMITS",
    "DEFAULT_POSTURES",
    "ENGAGED_MIN_DEG",
    "FINGERS",
    "HOLD",
    "RELAX_ANGLES",
    "TIGHTEN",
    "TIGHTEN_STEP_DEG",
    "Posture",
    "resolve_postures",
    "tighten",
]

FINGERS = ("thumb", "index", "middle", "ring", "little")

HOLD = "hold"
TIGHTEN = "tighten"

Posture = tuple[int, int, int, int, int] | str
"""Five flexion angles (degrees), or the behaviour :data:`HOLD` or :data:`TIGHTEN`."""

DEFAULT_LIMITS: tuple[tuple[int, int], ...] = ((5, 150), (5, 170), (5, 170), (5, 170), (5, 170))
"""(min, max) flexion per finger in degrees; must equal ``CONFIG`` in rob0142.ino."""

RELAX_ANGLES: tuple[int, int, int, int, int] = (15, 20, 20, 20, 20)
"""Posture on boot and on the watchdog timeout; must equal ``relax_deg`` in rob0142.ino."""

TIGHTEN_STEP_DEG = 10
"""Degrees added per ``tighten_grip`` to every engaged finger."""

ENGAGED_MIN_DEG = 45
"""A finger flexed at least this much is part of the grip; straighter fingers are left alone by
``tighten_grip`` so that, e.g., the pointing index of ``finger_point`` stays straight."""

DEFAULT_POSTURES: dict[str, Posture] = {
    #                        thumb index middle ring little
    "open_hand":              (0, 0, 0, 0, 0),
    "relax":                  RELAX_ANGLES,
    "power_grasp":            (120, 160, 160, 160, 160),
    "closed_pinch":           (105, 110, 20, 20, 20),
    "open_pinch":             (60, 60, 20, 20, 20),
    "key_grip":               (100, 130, 150, 150, 150),
    "finger_point":           (120, 0, 170, 170, 170),
    "l_grip":                 (0, 0, 170, 170, 170),
    "wrist_flex":             HOLD,
    "wrist_extend":           HOLD,
    "wrist_pronate":          HOLD,
    "wrist_supinate":         HOLD,
    "two_finger_closed_pinch": (110, 110, 110, 20, 20),
    "tripod_grip":            (85, 90, 90, 30, 30),
    "hook_grip":              (0, 140, 140, 140, 140),
    "spherical_grip":         (80, 90, 90, 90, 90),
    "tighten_grip":           TIGHTEN,
    "hold":                   HOLD,
    "release":                (0, 0, 0, 0, 0),
}  # fmt: skip
"""The 19 actuations of the paper's profile and the ROB0142 posture of each."""


def _check_posture(name: str, posture: object) -> Posture:
    if isinstance(posture, str):
        if posture not in (HOLD, TIGHTEN):
            raise ValueError(
                f"posture of {name!r} is {posture!r}; use 5 angles, {HOLD!r} or {TIGHTEN!r}"
            )
        return posture
    try:
        values = tuple(posture)  # type: ignore[call-overload]
    except TypeError:
        raise ValueError(f"posture of {name!r} must be 5 angles, got {posture!r}") from None
    if len(values) != N_FINGERS:
        raise ValueError(
            f"posture of {name!r} needs {N_FINGERS} angles ({', '.join(FINGERS)}), "
            f"got {len(values)}"
        )
    out = []
    for finger, a in zip(FINGERS, values, strict=True):
        try:
            ok = not isinstance(a, bool) and float(a).is_integer() and 0 <= a <= ANGLE_MAX
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(
                f"posture of {name!r}: {finger} angle {a!r} must be an integer 0-{ANGLE_MAX}"
            )
        out.append(int(a))
    return tuple(out)  # type: ignore[return-value]


def resolve_postures(
    actuations: Iterable[str] | None = None,
    overrides: Mapping[str, Sequence[int] | str] | None = None,
) -> dict[str, Posture]:
    """The posture of every actuation of a vocabulary.

    Parameters
    ----------
    actuations : iterable of str, optional
        The vocabulary (a profile's ``actuations``); the 19 default names when omitted.
    overrides : mapping, optional
        Extra or replacement postures: name -> 5 angles, ``"hold"`` or ``"tighten"``.

    Returns
    -------
    dict
        name -> posture, in vocabulary order.

    Raises
    ------
    UnknownLabelError
        Naming every actuation of the vocabulary that has no posture.
    ValueError
        For a malformed override.
    """
    table: dict[str, Posture] = dict(DEFAULT_POSTURES)
    for name, posture in (overrides or {}).items():
        table[name] = _check_posture(name, posture)
    names = list(DEFAULT_POSTURES) if actuations is None else list(actuations)
    missing = [n for n in names if n not in table]
    if missing:
        raise UnknownLabelError(
            f"no ROB0142 posture for actuation(s) {', '.join(map(repr, missing))}; "
            "pass them in postures={name: (thumb, index, middle, ring, little)}"
        )
    return {n: table[n] for n in names}


def tighten(
    angles: Sequence[int],
    step_deg: int = TIGHTEN_STEP_DEG,
    engaged_min_deg: int = ENGAGED_MIN_DEG,
) -> tuple[int, ...]:
    """Close the engaged fingers of a grip by ``step_deg`` degrees.

    Fingers flexed less than ``engaged_min_deg`` stay where they are.  The result is capped at
    180 degrees; the hand then clamps it to each finger's safe maximum.
    """
    return tuple(
        min(ANGLE_MAX, a + step_deg) if a >= engaged_min_deg else a for a in angles
    )
