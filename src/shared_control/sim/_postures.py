"""Hand postures and motions: what each actuation name of a profile does to the simulated hand.

Every actuation of the paper's profile maps to joint targets (radians) for the 21 prosthesis
actuators (the 20 of the Shadow hand plus the forearm roll ``ROLL``). A posture may set only some
actuators: finger grips leave the wrist and forearm where they are, wrist motions leave the
fingers. The environment moves from the current targets to the new ones over
:data:`RAMP_S` seconds of simulated time (linear interpolation), like a prosthesis motor
controller would.

Four actuations are relative to the current state rather than fixed postures:

* ``hold``: keep the commanded targets (no new command; a ramp under way completes, so a
  grasp that was closing keeps its full squeeze);
* ``tighten_grip``: close the current grip further (each flexion target moved toward its
  flexed limit by :data:`TIGHTEN_STEP_RAD`, up to :data:`TIGHTEN_MAX_STEPS` steps), which
  raises the grip force since the fingers are already blocked by the object; commanding the
  same grip again afterwards keeps that extra closure (a new grip or ``release`` drops it);
* ``release``: open the fingers from the current grip (flexion targets back to the open-hand
  values, abduction and wrist unchanged);
* ``relax``: the neutral resting posture of every actuator, wrist and forearm included.

Joint names follow the Shadow hand: ``J3`` abduction, ``J2`` knuckle (MCP) flexion, ``J1``
middle+distal flexion (the distal joint is coupled by a tendon), ``LFJ4`` little-finger
metacarpal cupping, ``THJ4`` thumb base rotation (opposition), ``THJ3`` thumb flexion toward
the palm, ``THJ2``/``THJ1`` thumb middle joints, ``THJ0`` thumb tip flexion, ``WRJ1``
radial/ulnar deviation, ``WRJ0`` wrist flexion/extension.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = [
    "ACTUATOR_NAMES",
    "FINGER_ACTUATORS",
    "GRIP_FLEXION",
    "POSTURES",
    "POSTURE_DOCS",
    "RAMP_S",
    "RELATIVE_ACTUATIONS",
    "ROLL",
    "TIGHTEN_MAX_STEPS",
    "TIGHTEN_STEP_RAD",
    "WRIST_ACTUATORS",
]

#: Name of the forearm roll actuator added to the hand (pronation < 0 < supination... see docs).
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

#: Flexion actuators and the sign that closes them (tighten_grip moves these, release opens them).
GRIP_FLEXION: MappingProxyType = MappingProxyType({
    "FFJ2": 1.0, "FFJ1": 1.0, "MFJ2": 1.0, "MFJ1": 1.0, "RFJ2": 1.0, "RFJ1": 1.0,
    "LFJ2": 1.0, "LFJ1": 1.0, "THJ3": 1.0, "THJ0": -1.0,
})  # fmt: skip

#: Seconds of simulated time over which targets move to a new posture.
RAMP_S = 0.3
#: Extra flexion added per tighten_grip step (rad), and the number of steps allowed.
TIGHTEN_STEP_RAD = 0.2
TIGHTEN_MAX_STEPS = 4

#: Actuations that are relative to the current targets (not a table entry).
RELATIVE_ACTUATIONS: tuple[str, ...] = ("hold", "tighten_grip", "release")

_OPEN_FINGERS = {
    "FFJ3": -0.2, "FFJ2": 0.0, "FFJ1": 0.0,
    "MFJ3": 0.0, "MFJ2": 0.0, "MFJ1": 0.0,
    "RFJ3": 0.1, "RFJ2": 0.0, "RFJ1": 0.0,
    "LFJ4": 0.0, "LFJ3": 0.2, "LFJ2": 0.0, "LFJ1": 0.0,
    "THJ4": 0.0, "THJ3": 0.0, "THJ2": 0.0, "THJ1": 0.0, "THJ0": 0.0,
}  # fmt: skip


def _fingers(**over: float) -> dict[str, float]:
    """Open-hand finger targets with some joints overridden."""
    base = dict(_OPEN_FINGERS)
    base.update(over)
    return base


def _curl(f: str, mcp: float, pip: float) -> dict[str, float]:
    return {f"{f}J2": mcp, f"{f}J1": pip}


_THUMB_OPPOSE = {"THJ4": 1.0, "THJ3": 0.9, "THJ2": 0.1, "THJ1": 0.0, "THJ0": -0.3}

# (targets, docstring) per posture; the docstrings become POSTURE_DOCS and docs/simulation.md.
_TABLE: dict[str, tuple[dict[str, float], str]] = {
    "open_hand": (
        _fingers(),
        "All fingers extended and slightly spread, thumb extended away from the palm; wrist and "
        "forearm unchanged. The pre-shape before any grasp.",
    ),
    "relax": (
        {**_fingers(FFJ3=0.0, RFJ3=0.0, LFJ3=0.0, **_curl("FF", 0.3, 0.3),
                    **_curl("MF", 0.35, 0.35), **_curl("RF", 0.4, 0.4), **_curl("LF", 0.45, 0.4),
                    THJ4=0.3, THJ3=0.2), "WRJ1": 0.0, "WRJ0": 0.0, ROLL: 0.0},
        "Neutral rest: fingers lightly curled (0.3-0.45 rad), thumb relaxed, wrist and forearm "
        "back to zero.",
    ),
    "power_grasp": (
        _fingers(FFJ3=0.0, RFJ3=0.0, LFJ3=0.0, **_curl("FF", 1.2, 1.0), **_curl("MF", 1.25, 1.0),
                 **_curl("RF", 1.3, 1.0), **_curl("LF", 1.35, 1.0), LFJ4=0.4,
                 THJ4=1.0, THJ3=1.1, THJ2=0.2, THJ1=0.3, THJ0=-0.6),
        "All five digits flex around the object: knuckles 1.2-1.35 rad, middle joints 1.0 rad, "
        "thumb opposed and wrapped over the fingers.",
    ),
    "closed_pinch": (
        _fingers(**_curl("FF", 0.85, 0.75), **_curl("MF", 1.5, 1.5), **_curl("RF", 1.5, 1.5),
                 **_curl("LF", 1.5, 1.5), **_THUMB_OPPOSE),
        "Index tip meets the opposed thumb tip (precision pinch); middle, ring and little "
        "fingers folded into the palm.",
    ),
    "open_pinch": (
        _fingers(**_curl("FF", 0.5, 0.4), **_curl("MF", 1.5, 1.5), **_curl("RF", 1.5, 1.5),
                 **_curl("LF", 1.5, 1.5), THJ4=1.0, THJ3=0.6, THJ2=0.0, THJ0=-0.1),
        "Pre-shape of the pinch: index and thumb apart (about 5 cm), other fingers folded.",
    ),
    "key_grip": (
        _fingers(FFJ3=0.0, **_curl("FF", 1.3, 1.4), **_curl("MF", 1.5, 1.5),
                 **_curl("RF", 1.5, 1.5), **_curl("LF", 1.5, 1.5),
                 THJ4=0.2, THJ3=0.9, THJ2=0.2, THJ1=0.4, THJ0=-0.4),
        "Lateral (key) grip: all fingers curled, the thumb pad presses onto the side of the "
        "curled index finger.",
    ),
    "finger_point": (
        _fingers(FFJ3=0.0, **_curl("MF", 1.5, 1.5), **_curl("RF", 1.5, 1.5),
                 **_curl("LF", 1.5, 1.5), THJ4=0.6, THJ3=1.1, THJ0=-0.5),
        "Index finger straight, the other fingers and the thumb folded (pressing buttons, "
        "switches).",
    ),
    "l_grip": (
        _fingers(FFJ3=0.0, **_curl("MF", 1.5, 1.5), **_curl("RF", 1.5, 1.5),
                 **_curl("LF", 1.5, 1.5), THJ4=-0.5, THJ3=0.0, THJ2=0.0, THJ1=0.0, THJ0=0.0),
        "L shape: index straight, thumb straight and abducted at a right angle, other fingers "
        "folded. A force-independent final position.",
    ),
    "two_finger_closed_pinch": (
        _fingers(MFJ3=0.0, **_curl("FF", 0.85, 0.75), **_curl("MF", 0.9, 0.75),
                 **_curl("RF", 1.5, 1.5), **_curl("LF", 1.5, 1.5), **_THUMB_OPPOSE),
        "Index and middle tips together against the opposed thumb; ring and little folded.",
    ),
    "tripod_grip": (
        _fingers(FFJ3=0.1, MFJ3=0.0, **_curl("FF", 0.8, 0.6), **_curl("MF", 0.85, 0.6),
                 **_curl("RF", 1.5, 1.5), **_curl("LF", 1.5, 1.5),
                 THJ4=1.0, THJ3=1.0, THJ2=0.2, THJ1=0.1, THJ0=-0.3),
        "Tripod (three-jaw chuck): thumb, index and middle tips meet around a small round "
        "object; ring and little folded.",
    ),
    "hook_grip": (
        _fingers(FFJ3=0.0, RFJ3=0.0, LFJ3=0.0, **_curl("FF", 1.2, 1.1), **_curl("MF", 1.25, 1.1),
                 **_curl("RF", 1.3, 1.1), **_curl("LF", 1.35, 1.1), THJ4=0.0, THJ3=0.0),
        "Hook: the four fingers wrapped (knuckles 1.2-1.35 rad, middle joints 1.1 rad), "
        "thumb extended (carrying a handle or bag).",
    ),
    "spherical_grip": (
        _fingers(FFJ3=-0.25, MFJ3=0.0, RFJ3=0.15, LFJ3=0.3, **_curl("FF", 0.8, 0.8),
                 **_curl("MF", 0.8, 0.8), **_curl("RF", 0.85, 0.8), **_curl("LF", 0.9, 0.8),
                 LFJ4=0.5, THJ4=1.0, THJ3=1.0, THJ2=0.15, THJ1=0.2, THJ0=-0.4),
        "Spread fingers curved around a ball (cap, bulb): knuckles and middle joints about "
        "0.8 rad, fingers spread, thumb opposed.",
    ),
    "wrist_flex": (
        {"WRJ0": -0.6},
        "Wrist flexion to -0.6 rad (palm toward the forearm); fingers unchanged.",
    ),
    "wrist_extend": (
        {"WRJ0": 0.45},
        "Wrist extension to +0.45 rad (back of the hand toward the forearm); fingers unchanged.",
    ),
    "wrist_pronate": (
        {ROLL: -1.2},
        "Forearm pronation: roll to -1.2 rad (palm turns down); fingers unchanged.",
    ),
    "wrist_supinate": (
        {ROLL: 1.2},
        "Forearm supination: roll to +1.2 rad (palm turns up); fingers unchanged.",
    ),
}

#: Posture targets (radians) per actuation name; actuators not listed keep their current target.
POSTURES: MappingProxyType = MappingProxyType(
    {k: MappingProxyType(dict(v[0])) for k, v in _TABLE.items()}
)

#: One sentence per actuation (postures and the relative ones).
POSTURE_DOCS: MappingProxyType = MappingProxyType({
    **{k: v[1] for k, v in _TABLE.items()},
    "hold": "Keep the commanded targets (a motion under way completes); the profile's safe "
            "actuation.",
    "tighten_grip": f"Close the current grip further: flexion targets +{TIGHTEN_STEP_RAD} rad "
                    f"per step (a step on entry, then one every {2 * RAMP_S:.1f} s while it "
                    f"lasts, at most {TIGHTEN_MAX_STEPS}).",
    "release": "Open from the current grip: flexion targets back to open_hand, abduction, "
               "wrist and forearm unchanged.",
})  # fmt: skip
