"""One posture truth: what each actuation of a profile does to a hand, for every back end.

Each of the paper's 19 actuations is either a :class:`HandPosture` -- normalised targets that the
simulated Shadow hand and the ROB0142 driver both map to their own joints -- or one of the
relative actuations (:data:`~shared_control.data.RELATIVE_ACTUATIONS`: ``hold``,
``tighten_grip``, ``release``), whose meaning :meth:`PostureTable.step` defines once for every
back end.

Fields of a posture (``None`` = leave as it is, so wrist motions keep the fingers and finger
grips keep the wrist):

====================  ===========  ===========================================================
field                 range        meaning
====================  ===========  ===========================================================
``thumb`` ...         0 .. 1       flexion of each digit (:data:`FINGERS`): 0 straight (open),
``little``                         1 fully curled, as a fraction of the digit's range of motion
``thumb_opposition``  -1 .. 1      thumb rotation: 0 beside the index in the palm plane, 1 fully
                                   opposed in front of the palm, -1 swung out (an L shape)
``spread``            0 .. 1       abduction of the four fingers: 0 together, 1 fully spread
``wrist_flexion``     -1 .. 1      +1 full flexion (palm toward the forearm), -1 full extension
``wrist_deviation``   -1 .. 1      +1 full radial, -1 full ulnar deviation
``forearm_rotation``  -1 .. 1      +1 full supination (palm up), -1 full pronation (palm down)
====================  ===========  ===========================================================

Signed fields are fractions of the joint's range on that side of neutral.  The default table was
derived from the simulation's tuned joint targets (finger flexion = (MCP + PIP) / (2 x 90 deg),
thumb flexion = the mean of its base and tip flexion fractions), rounded to two decimals.  The
ROB0142 has one servo per digit and no wrist: it uses the five flexions only.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from shared_control._numbers import check_number
from shared_control.data._vocabulary import RELATIVE_ACTUATIONS
from shared_control.errors import ProfileError, UnknownLabelError
from shared_control.state import read_regular

__all__ = [
    "DEFAULT_POSTURES",
    "ENGAGED_MIN",
    "FINGERS",
    "POSTURE_FIELDS",
    "TIGHTEN_MAX_STEPS",
    "TIGHTEN_STEP",
    "HandPosture",
    "HandState",
    "PostureTable",
    "load_postures",
    "resolve_postures",
]

#: The five digits, in the order every back end uses (the ROB0142's servo order).
FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")

#: Every field of a :class:`HandPosture` with its allowed (low, high) range.
POSTURE_FIELDS: Mapping[str, tuple[float, float]] = {
    **{f: (0.0, 1.0) for f in FINGERS},
    "thumb_opposition": (-1.0, 1.0),
    "spread": (0.0, 1.0),
    "wrist_flexion": (-1.0, 1.0),
    "wrist_deviation": (-1.0, 1.0),
    "forearm_rotation": (-1.0, 1.0),
}

#: Flexion added to every engaged digit by one ``tighten_grip`` step (normalised units; about
#: 0.2 rad on each finger joint of the Shadow hand, 20 degrees on a ROB0142 finger).
TIGHTEN_STEP: float = 0.125
#: At most this many ``tighten_grip`` steps on top of the grip in force.
TIGHTEN_MAX_STEPS: int = 4
#: A digit flexed at least this much takes part in the grip; straighter digits are left alone by
#: ``tighten_grip`` (the pointing index of ``finger_point`` stays straight).
ENGAGED_MIN: float = 0.3

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class HandPosture:
    """Normalised posture targets; ``None`` fields leave that part of the hand as it is.

    Parameters
    ----------
    thumb, index, middle, ring, little : float, optional
        Flexion, 0 (straight) .. 1 (fully curled).
    thumb_opposition : float, optional
        -1 (swung out) .. 0 (in the palm plane) .. 1 (fully opposed).
    spread : float, optional
        Finger abduction, 0 (together) .. 1 (fully spread).
    wrist_flexion, wrist_deviation, forearm_rotation : float, optional
        -1 .. 1: flexion / radial deviation / supination positive.
    description : str
        One sentence for people (not compared).

    Raises
    ------
    ValueError
        Naming the field when a value is not a finite number in its range.
    """

    thumb: float | None = None
    index: float | None = None
    middle: float | None = None
    ring: float | None = None
    little: float | None = None
    thumb_opposition: float | None = None
    spread: float | None = None
    wrist_flexion: float | None = None
    wrist_deviation: float | None = None
    forearm_rotation: float | None = None
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for name, (lo, hi) in POSTURE_FIELDS.items():
            value = getattr(self, name)
            if value is None:
                continue
            object.__setattr__(self, name, check_number(value, name, low=lo, high=hi))
        if not isinstance(self.description, str):
            raise ValueError(f"description must be text, got {type(self.description).__name__}")

    @property
    def flexion(self) -> tuple[float | None, ...]:
        """The five digit flexions in :data:`FINGERS` order (``None`` where not set)."""
        return tuple(getattr(self, f) for f in FINGERS)

    @property
    def moves_fingers(self) -> bool:
        """Whether the posture sets any digit flexion (a grip), not only the wrist."""
        return any(v is not None for v in self.flexion)

    @property
    def is_complete(self) -> bool:
        """Whether every field is set."""
        return all(getattr(self, f) is not None for f in POSTURE_FIELDS)

    def over(self, base: HandPosture) -> HandPosture:
        """This posture applied to ``base``: its set fields, ``base``'s for the others."""
        values = {f: getattr(self, f) for f in POSTURE_FIELDS}
        merged = {f: getattr(base, f) if v is None else v for f, v in values.items()}
        return HandPosture(**merged, description=self.description)

    def to_dict(self) -> dict[str, float]:
        """The set fields (the TOML override format)."""
        return {f: v for f in POSTURE_FIELDS if (v := getattr(self, f)) is not None}


@dataclass(frozen=True)
class HandState:
    """What a back end has commanded, as the relative actuations need it.

    Attributes
    ----------
    posture : HandPosture
        The complete commanded posture (every field set).
    grip : HandPosture or None
        The finger posture in force, before any tightening (``None`` after ``release`` or at
        the start): what ``tighten_grip`` closes further.
    grip_name : str or None
        The actuation that set ``grip``.
    tightened : int
        ``tighten_grip`` steps applied on top of ``grip`` (0 .. :data:`TIGHTEN_MAX_STEPS`).
    """

    posture: HandPosture
    grip: HandPosture | None = None
    grip_name: str | None = None
    tightened: int = 0

    def __post_init__(self) -> None:
        if not self.posture.is_complete:
            missing = [f for f in POSTURE_FIELDS if getattr(self.posture, f) is None]
            raise ValueError(f"a hand state needs a complete posture; missing {missing}")


def _is_real(value: object) -> bool:
    return (
        isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    )


def _tightened(grip: HandPosture, steps: int) -> dict[str, float]:
    """Digit flexions of ``grip`` after ``steps`` tighten steps (engaged digits only)."""
    out = {}
    for f in FINGERS:
        v = getattr(grip, f)
        if v is not None and v >= ENGAGED_MIN:
            out[f] = min(1.0, v + TIGHTEN_STEP * steps)
    return out


def _p(
    thumb: float, index: float, middle: float, ring: float, little: float,
    opposition: float, spread: float, doc: str,
) -> HandPosture:
    """A finger grip (five flexions, opposition, spread); the wrist is left as it is."""
    return HandPosture(
        thumb, index, middle, ring, little, thumb_opposition=opposition, spread=spread,
        description=doc,
    )


_DEFAULTS: dict[str, HandPosture | str] = {
    #                           thumb index middle ring little  opp  spread
    "open_hand": _p(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5,
                    "All digits extended and slightly spread, thumb beside the palm: the "
                    "pre-shape before any grasp."),
    "relax": HandPosture(0.08, 0.19, 0.22, 0.25, 0.27, thumb_opposition=0.29, spread=0.0,
                         wrist_flexion=0.0, wrist_deviation=0.0, forearm_rotation=0.0,
                         description="Neutral rest: fingers lightly curled, thumb relaxed, "
                                     "wrist and forearm back to neutral."),
    "power_grasp": _p(0.64, 0.70, 0.72, 0.73, 0.75, 0.95, 0.0,
                      "All five digits flex around the object, thumb opposed and wrapped over "
                      "the fingers."),
    "closed_pinch": _p(0.46, 0.51, 0.95, 0.95, 0.95, 0.95, 0.5,
                       "Index tip meets the opposed thumb tip; middle, ring and little folded."),
    "open_pinch": _p(0.28, 0.29, 0.95, 0.95, 0.95, 0.95, 0.5,
                     "Pre-shape of the pinch: index and thumb apart, the other fingers folded."),
    "key_grip": _p(0.50, 0.86, 0.95, 0.95, 0.95, 0.19, 0.3,
                   "Lateral grip: fingers curled, the thumb pad presses on the side of the "
                   "curled index."),
    "finger_point": _p(0.61, 0.0, 0.95, 0.95, 0.95, 0.57, 0.3,
                       "Index straight, the other fingers and the thumb folded (buttons, "
                       "switches)."),
    "l_grip": _p(0.0, 0.0, 0.95, 0.95, 0.95, -0.48, 0.3,
                 "L shape: index and thumb straight at a right angle, the other fingers folded."),
    "wrist_flex": HandPosture(wrist_flexion=0.86,
                              description="Wrist flexion (palm toward the forearm); digits "
                                          "unchanged."),
    "wrist_extend": HandPosture(wrist_flexion=-0.92,
                                description="Wrist extension (back of the hand toward the "
                                            "forearm); digits unchanged."),
    "wrist_pronate": HandPosture(forearm_rotation=-0.75,
                                 description="Forearm pronation (palm turns down); digits "
                                             "unchanged."),
    "wrist_supinate": HandPosture(forearm_rotation=0.75,
                                  description="Forearm supination (palm turns up); digits "
                                              "unchanged."),
    "two_finger_closed_pinch": _p(0.46, 0.51, 0.53, 0.95, 0.95, 0.95, 0.5,
                                  "Index and middle tips against the opposed thumb; ring and "
                                  "little folded."),
    "tripod_grip": _p(0.50, 0.45, 0.46, 0.95, 0.95, 0.95, 0.2,
                      "Thumb, index and middle tips meet around a small object; ring and "
                      "little folded."),
    "hook_grip": _p(0.0, 0.73, 0.75, 0.76, 0.78, 0.0, 0.0,
                    "The four fingers wrapped as a hook, thumb extended (a handle, a bag)."),
    "spherical_grip": _p(0.54, 0.51, 0.51, 0.53, 0.54, 0.95, 0.7,
                         "Spread fingers curved around a ball, thumb opposed."),
    "tighten_grip": "tighten_grip",
    "hold": "hold",
    "release": "release",
}  # fmt: skip

#: The 19 actuations of the paper's profile: a posture each, or a relative actuation's name.
DEFAULT_POSTURES: Mapping[str, HandPosture | str] = dict(_DEFAULTS)

_RELATIVE_DOCS = {
    "hold": "Keep the commanded targets.",
    "tighten_grip": f"Close the engaged digits (flexion >= {ENGAGED_MIN}) of the grip in force "
    f"by {TIGHTEN_STEP} per step, at most {TIGHTEN_MAX_STEPS} steps; a new grip or release "
    "starts again from zero.",
    "release": "Open the digits from the current grip (flexion back to open_hand's); "
    "opposition, spread and wrist unchanged.",
}


class PostureTable(Mapping[str, "HandPosture | str"]):
    """The postures of a vocabulary, with the semantics of the relative actuations.

    Made by :func:`resolve_postures`.  A mapping name -> :class:`HandPosture` or relative
    actuation name (``"hold"``, ``"tighten_grip"``, ``"release"``), in vocabulary order.
    """

    def __init__(self, entries: Mapping[str, HandPosture | str]) -> None:
        self._entries = dict(entries)

    def __getitem__(self, name: str) -> HandPosture | str:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"PostureTable({list(self._entries)})"

    def relative(self, name: str) -> str | None:
        """The relative actuation ``name`` performs, or ``None`` for a posture."""
        entry = self._entry(name)
        return entry if isinstance(entry, str) else None

    def description(self, name: str) -> str:
        """One sentence saying what actuation ``name`` does."""
        entry = self._entry(name)
        return _RELATIVE_DOCS[entry] if isinstance(entry, str) else entry.description

    def start(self, posture: HandPosture | None = None) -> HandState:
        """A state to begin with: ``posture`` (the table's ``relax`` by default) with every
        field it leaves unset taken from the default ``relax`` posture; no grip in force."""
        if posture is None:
            relax = self._entries.get("relax")
            posture = relax if isinstance(relax, HandPosture) else None
        base = DEFAULT_POSTURES["relax"]
        assert isinstance(base, HandPosture)
        return HandState(base if posture is None else posture.over(base))

    def step(self, state: HandState, name: str) -> HandState:
        """The hand state after actuation ``name``: the one definition every back end follows.

        - a posture is applied over the commanded one (unset fields unchanged); when it moves
          digits it becomes the grip in force (re-commanding the grip in force keeps the
          tightening already added, any other grip starts untightened);
        - ``hold`` keeps the state;
        - ``tighten_grip`` adds one step (up to :data:`TIGHTEN_MAX_STEPS`) to the engaged digits
          of the grip in force (of the commanded posture when there is none);
        - ``release`` sets the digit flexions to ``open_hand``'s (0 when the table has no
          ``open_hand``) and clears the grip.

        Raises
        ------
        UnknownLabelError
            When ``name`` is not in the table.
        """
        entry = self._entry(name)
        if entry == "hold":
            return state
        if entry == "tighten_grip":
            grip = state.grip if state.grip is not None else state.posture
            steps = min(state.tightened + 1, TIGHTEN_MAX_STEPS)
            posture = replace(state.posture, **_tightened(grip, steps))
            return HandState(posture, grip, state.grip_name, steps)
        if entry == "release":
            opened = self._entries.get("open_hand")
            flex = opened.flexion if isinstance(opened, HandPosture) else (0.0,) * len(FINGERS)
            opened_flex = {f: 0.0 if v is None else v for f, v in zip(FINGERS, flex, strict=True)}
            posture = replace(state.posture, **opened_flex)
            return HandState(posture)
        assert isinstance(entry, HandPosture)
        posture = entry.over(state.posture)
        if not entry.moves_fingers:
            return replace(state, posture=posture)
        steps = state.tightened if name == state.grip_name else 0
        if steps:
            posture = replace(posture, **_tightened(posture, steps))
        return HandState(posture, entry.over(state.posture), name, steps)

    def _entry(self, name: str) -> HandPosture | str:
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise UnknownLabelError(
                f"unknown actuation {name!r}; known: {', '.join(self._entries)}"
            ) from None


def _check_override(name: object, value: object, problems: list[str]) -> HandPosture | str | None:
    where = f"postures.{name}"
    if not isinstance(name, str) or not _NAME_RE.match(name):
        problems.append(f"{where}: an actuation name is snake_case (a-z, 0-9, _; letter first)")
        return None
    if name in RELATIVE_ACTUATIONS:
        problems.append(f"{where}: {name!r} is a relative actuation; its meaning is fixed")
        return None
    if isinstance(value, HandPosture):
        return value
    if isinstance(value, str):
        if value not in RELATIVE_ACTUATIONS:
            problems.append(
                f"{where}: {value!r} is not a relative actuation "
                f"({', '.join(RELATIVE_ACTUATIONS)}); give a table of posture fields"
            )
            return None
        return value
    if isinstance(value, Sequence):
        if len(value) != len(FINGERS):
            problems.append(
                f"{where}: a list must hold the {len(FINGERS)} flexions "
                f"({', '.join(FINGERS)}), got {len(value)} values"
            )
            return None
        value = dict(zip(FINGERS, value, strict=True))
    if not isinstance(value, Mapping):
        problems.append(
            f"{where}: expected a table of posture fields, a list of {len(FINGERS)} flexions "
            f"or a relative actuation, got {type(value).__name__}"
        )
        return None
    known = (*POSTURE_FIELDS, "description")
    bad = [k for k in value if k not in known]
    for k in bad:
        problems.append(f"{where}.{k}: unknown field (known: {', '.join(known)})")
    ok = True
    for k, v in value.items():
        if k in POSTURE_FIELDS:
            lo, hi = POSTURE_FIELDS[k]
            if not _is_real(v) or not lo <= v <= hi:
                problems.append(f"{where}.{k}: {v!r} is not a number in {lo:g}..{hi:g}")
                ok = False
        elif k == "description" and not isinstance(v, str):
            problems.append(f"{where}.description: must be text")
            ok = False
    if not bad and not any(k in POSTURE_FIELDS for k in value):
        problems.append(f"{where}: sets no posture field (use \"hold\" to keep the hand)")
        return None
    if bad or not ok:
        return None
    return HandPosture(**value)


def resolve_postures(
    actuations: Sequence[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> PostureTable:
    """The posture of every actuation of a vocabulary, with the user's overrides.

    Parameters
    ----------
    actuations : sequence of str, optional
        The vocabulary (a profile's ``actuations``); the 19 default names when omitted.
    overrides : mapping, optional
        name -> posture, each a table of posture fields (``{"thumb": 0.6, "index": 0.8, ...}``,
        unset fields leave the hand as it is), a list of the five digit flexions, a
        :class:`HandPosture`, or the name of a relative actuation (``"tighten_grip"``).  The
        relative actuations themselves cannot be overridden.  As read by :func:`load_postures`.

    Returns
    -------
    PostureTable
        In vocabulary order.

    Raises
    ------
    ProfileError
        Listing every malformed override with its location (``postures.my_grip.thumb: ...``);
        a ``ValueError``.
    UnknownLabelError
        Naming every actuation of the vocabulary that has no posture.
    """
    table: dict[str, HandPosture | str] = dict(DEFAULT_POSTURES)
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ProfileError(f"postures: expected a table, got {type(overrides).__name__}")
    problems: list[str] = []
    for name, value in (overrides or {}).items():
        entry = _check_override(name, value, problems)
        if entry is not None:
            table[name] = entry
    if problems:
        raise ProfileError(problems)
    if actuations is None:
        names = list(DEFAULT_POSTURES)
    elif isinstance(actuations, str) or not all(isinstance(n, str) for n in actuations):
        raise ValueError(f"actuations must be a sequence of names, got {actuations!r}")
    else:
        names = list(actuations)
    missing = [n for n in names if n not in table]
    if missing:
        raise UnknownLabelError(
            f"no posture for actuation(s) {', '.join(map(repr, missing))}; give each one in "
            "the posture overrides (a table of fields such as thumb = 0.6, index = 0.8)"
        )
    return PostureTable({n: table[n] for n in names})


def load_postures(path: str | Path) -> dict[str, HandPosture | str]:
    """Read posture overrides from the ``[postures]`` table of a TOML file.

    ::

        [postures.my_grip]          # fields as in HandPosture; unset ones are left alone
        thumb = 0.6
        index = 0.8
        middle = 0.8
        description = "my grip"

        [postures]
        squeeze = "tighten_grip"    # another name for a relative actuation

    Returns
    -------
    dict
        name -> :class:`HandPosture` or relative actuation name, for :func:`resolve_postures`.

    Raises
    ------
    ProfileError
        Naming the file and every problem (unreadable, not TOML, no ``[postures]`` table, bad
        names, fields or values).
    """
    source = str(path)
    try:
        raw = read_regular(path, 1_000_000, label="",
                           error=lambda m: ProfileError(m, source=source))
    except OSError as exc:
        raise ProfileError(f"cannot read postures: {exc.strerror or exc}", source=source) from None
    if len(raw) > 1_000_000:
        raise ProfileError("posture file larger than 1 MB", source=source)
    try:
        data = tomllib.loads(raw.decode("utf-8").removeprefix("\ufeff"))  # BOM: no content
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ProfileError(f"invalid TOML: {exc}", source=source) from None
    table = data.get("postures")
    if not isinstance(table, dict):
        raise ProfileError("no [postures] table", source=source)
    problems: list[str] = []
    out: dict[str, HandPosture | str] = {}
    for name, value in table.items():
        entry = _check_override(name, value, problems)
        if entry is not None:
            out[name] = entry
    if problems:
        raise ProfileError(problems, source=source)
    return out

