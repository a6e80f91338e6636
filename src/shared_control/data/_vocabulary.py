"""The words every layer shares: force states, relative actuations, label separator, hints.

Defined once here and exported by :mod:`shared_control.data`; the recognition, recall, control,
simulation and hardware layers import them rather than spelling them again.
"""

from __future__ import annotations

__all__ = [
    "FORCE_STATES",
    "HINT_MOTIONS",
    "HINT_POSTURES",
    "LABEL_SEP",
    "RELATIVE_ACTUATIONS",
]

#: The four force states detected from the finger force sensors, in this fixed order.
FORCE_STATES: tuple[str, ...] = ("no_contact", "touch", "slipping", "gripping")

#: Actuations defined relative to the hand's current targets rather than as a fixed posture:
#: ``hold`` keeps the commanded targets, ``tighten_grip`` closes the current grip a step
#: further, ``release`` opens the fingers from the current grip. A profile may use them as
#: any other actuation name; each actuation back end gives them their meaning.
RELATIVE_ACTUATIONS: tuple[str, ...] = ("hold", "tighten_grip", "release")

#: Separator of composite class labels such as ``"open_jar::untwist"`` (ADL, then sub-task).
#: Profile names are snake_case, so they never contain it.
LABEL_SEP: str = "::"

#: Values allowed for the ``motion`` generator hint (see ``profiles/README.md``).
HINT_MOTIONS: tuple[str, ...] = (
    "still",
    "reach",
    "retract",
    "lift",
    "lower",
    "carry",
    "twist",
    "sweep",
    "tilt",
    "pull",
    "push",
    "press",
    "fine",
)

#: Values allowed for the ``posture`` generator hint (forearm / arm posture).
HINT_POSTURES: tuple[str, ...] = ("neutral", "pronated", "supinated", "raised", "low")
