"""The user's profile: ADLs, their sub-tasks, recurrent loops and the actuation mapping.

A profile is what a prosthetist sets up once when the hand is fitted (the paper, Sec. V): for each
activity of daily living (ADL) the sub-tasks in their habitual order, which runs of sub-tasks repeat
(untwisting a jar cap, comb strokes), which sub-tasks are force-independent, and the actuation the
hand should perform for each (ADL, sub-task, force state). Profiles are TOML files; the format is
documented in ``profiles/README.md``.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from shared_control.data._vocabulary import FORCE_STATES, HINT_MOTIONS, HINT_POSTURES
from shared_control.errors import ProfileError, UnknownLabelError

__all__ = [
    "FORCE_STATES",
    "HINT_MOTIONS",
    "HINT_POSTURES",
    "PAPER_PROFILE_PATH",
    "Loop",
    "Profile",
    "SubtaskSpec",
    "default_profile",
]

#: The bundled profile of the paper (6 ADLs, 75 sub-tasks, 22 force-independent, 19 actuations).
PAPER_PROFILE_PATH: Path = Path(__file__).resolve().parent / "profiles" / "paper.toml"

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_TOP_KEYS = {"name", "description", "actuations", "safe_actuation", "adl"}
_ADL_KEYS = {"name", "description", "subtask", "loop"}
_SUBTASK_KEYS = {"name", "description", "force_independent", "actuation", "hints"}
_LOOP_KEYS = {"first", "last", "min_repeats", "max_repeats"}


@dataclass(frozen=True)
class Loop:
    """A recurrent run of sub-tasks.

    The contiguous run ``first .. last`` of the habitual order is performed ``n`` times in a row,
    ``min_repeats <= n <= max_repeats``, before the order goes on. ``first == last`` is a single
    sub-task looping on itself.

    Attributes
    ----------
    first, last : str
        First and last sub-task of the run (``first`` comes before or equals ``last``).
    min_repeats : int
        Fewest repetitions (>= 1).
    max_repeats : int or None
        Most repetitions; ``None`` means unbounded.
    """

    first: str
    last: str
    min_repeats: int = 1
    max_repeats: int | None = None


@dataclass(frozen=True)
class SubtaskSpec:
    """Everything the profile says about one sub-task of one ADL.

    Attributes
    ----------
    name : str
        Sub-task name.
    force_independent : bool
        True when the actuation is the same for every force state (a prescribed final posture).
    actuations : Mapping[str, str]
        Force state (every name in ``FORCE_STATES``) -> actuation.
    hints : Mapping[str, object]
        Optional generator hints for the synthetic twin (``motion``, ``posture``, ``contact``,
        ``grip``, ``duration_s``, ...); see ``profiles/README.md``.
    description : str
        Free text, may be empty.
    """

    name: str
    force_independent: bool
    actuations: Mapping[str, str] = field(hash=False)
    hints: Mapping[str, Any] = field(default_factory=dict, hash=False)
    description: str = ""

    def __post_init__(self) -> None:
        # Read-only views, so that a spec handed out by a Profile cannot change the profile.
        object.__setattr__(self, "actuations", MappingProxyType(dict(self.actuations)))
        object.__setattr__(self, "hints", MappingProxyType(dict(self.hints)))

    def __reduce__(self):
        # mappingproxy cannot be pickled; rebuild from plain dicts.
        return (
            SubtaskSpec,
            (
                self.name,
                self.force_independent,
                dict(self.actuations),
                dict(self.hints),
                self.description,
            ),
        )


@dataclass(frozen=True)
class _ADL:
    name: str
    description: str
    subtasks: tuple[SubtaskSpec, ...]
    loops: tuple[Loop, ...]
    index: Mapping[str, int]


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _fmt(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _type_name(value: object) -> str:
    return {dict: "table", list: "array", str: "string", bool: "boolean"}.get(
        type(value), type(value).__name__
    )


class _Checker:
    """Collects every problem of a profile dict, each with its location."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, where: str, message: str) -> None:
        self.problems.append(f"{where}: {message}")

    def name(self, where: str, value: object, what: str) -> str | None:
        if not isinstance(value, str):
            self.add(where, f"{what} must be a string, got {_type_name(value)} {_fmt(value)}")
            return None
        if not _NAME_RE.match(value):
            self.add(where, f"{what} {value!r} is not snake_case (a-z, 0-9, _; letter first)")
            return None
        return value

    def unknown_keys(self, where: str, table: Mapping, allowed: set[str]) -> None:
        for key in table:
            if key not in allowed:
                self.add(where, f"unknown key {_fmt(key)} (allowed: {', '.join(sorted(allowed))})")

    def text(self, where: str, table: Mapping, key: str) -> str:
        value = table.get(key, "")
        if not isinstance(value, str):
            self.add(f"{where}.{key}", f"must be a string, got {_type_name(value)}")
            return ""
        return value


def _check_hints(chk: _Checker, where: str, hints: object) -> dict[str, Any]:
    if not isinstance(hints, Mapping):
        chk.add(where, f"must be a table, got {_type_name(hints)}")
        return {}
    out: dict[str, Any] = {}
    for key, value in hints.items():
        loc = f"{where}.{key}"
        if not isinstance(key, str):
            chk.add(where, f"hint names must be strings, got {_fmt(key)}")
            continue
        if key == "motion":
            if value not in HINT_MOTIONS:
                chk.add(loc, f"unknown motion {_fmt(value)} (known: {', '.join(HINT_MOTIONS)})")
                continue
        elif key == "posture":
            if value not in HINT_POSTURES:
                chk.add(loc, f"unknown posture {_fmt(value)} (known: {', '.join(HINT_POSTURES)})")
                continue
        elif key == "contact":
            if not isinstance(value, bool):
                chk.add(loc, f"must be true or false, got {_fmt(value)}")
                continue
        elif key == "grip":
            if not _is_number(value) or not 0.0 <= float(value) <= 1.0:
                chk.add(loc, f"must be a number in [0, 1] (fraction of full grip), got {value!r}")
                continue
        elif key == "duration_s":
            if not _is_number(value) or float(value) <= 0.0:
                chk.add(loc, f"must be a positive number of seconds, got {_fmt(value)}")
                continue
        elif not (isinstance(value, str | bool) or _is_number(value)):
            # Unknown hints are free for generators, but must stay plain scalars.
            chk.add(loc, f"hint values must be strings, booleans or numbers, got {_fmt(value)}")
            continue
        out[key] = value
    return out


def _check_subtask(
    chk: _Checker, adl_where: str, i: int, raw: object, vocabulary: set[str] | None
) -> SubtaskSpec | None:
    if not isinstance(raw, Mapping):
        chk.add(f"{adl_where}.subtask[{i}]", f"must be a table, got {_type_name(raw)}")
        return None
    name = chk.name(f"{adl_where}.subtask[{i}].name", raw.get("name"), "sub-task name")
    where = f"{adl_where}.subtask.{name}" if name else f"{adl_where}.subtask[{i}]"
    chk.unknown_keys(where, raw, _SUBTASK_KEYS)
    description = chk.text(where, raw, "description")
    fi_raw = raw.get("force_independent")
    if fi_raw is not None and not isinstance(fi_raw, bool):
        chk.add(f"{where}.force_independent", f"must be true or false, got {_fmt(fi_raw)}")
        fi_raw = None
    ok = name is not None
    act = raw.get("actuation")
    actuations: dict[str, str] = {}

    def check_act(loc: str, value: object) -> bool:
        if not isinstance(value, str):
            chk.add(loc, f"actuation must be a string, got {_type_name(value)} {_fmt(value)}")
            return False
        if vocabulary is not None and value not in vocabulary:
            chk.add(loc, f"unknown actuation {value!r}")
            return False
        return True

    if act is None:
        chk.add(f"{where}.actuation", "missing")
        ok = False
        force_independent = bool(fi_raw)
    elif isinstance(act, str):
        force_independent = True
        if fi_raw is False:
            chk.add(
                f"{where}.actuation",
                "force_independent = false needs a table with one actuation per force state",
            )
            ok = False
        if check_act(f"{where}.actuation", act):
            actuations = dict.fromkeys(FORCE_STATES, act)
        else:
            ok = False
    elif isinstance(act, Mapping):
        force_independent = False
        if fi_raw is True:
            chk.add(
                f"{where}.actuation",
                "force_independent = true needs a single actuation string, not a table",
            )
            ok = False
        for key in act:
            if key not in FORCE_STATES:
                chk.add(
                    f"{where}.actuation",
                    f"unknown force state {_fmt(key)} (known: {', '.join(FORCE_STATES)})",
                )
                ok = False
        for state in FORCE_STATES:
            if state not in act:
                chk.add(f"{where}.actuation.{state}", "missing force state")
                ok = False
            elif check_act(f"{where}.actuation.{state}", act[state]):
                actuations[state] = act[state]
            else:
                ok = False
    else:
        chk.add(
            f"{where}.actuation",
            f"must be a string (force-independent) or a table of force states, "
            f"got {_type_name(act)}",
        )
        ok = False
        force_independent = bool(fi_raw)
    hints = _check_hints(chk, f"{where}.hints", raw.get("hints", {}))
    if not ok:
        return None
    return SubtaskSpec(
        name=name,
        force_independent=force_independent,
        actuations=MappingProxyType(actuations),
        hints=MappingProxyType(hints),
        description=description,
    )


def _check_loops(chk: _Checker, where: str, raw: object, order: list[str]) -> tuple[Loop, ...]:
    if not isinstance(raw, list):
        chk.add(f"{where}.loop", f"must be an array of tables, got {_type_name(raw)}")
        return ()
    index = {name: k for k, name in enumerate(order)}
    loops: list[tuple[int, int, Loop, str]] = []
    for j, item in enumerate(raw):
        loc = f"{where}.loop[{j}]"
        if not isinstance(item, Mapping):
            chk.add(loc, f"must be a table, got {_type_name(item)}")
            continue
        chk.unknown_keys(loc, item, _LOOP_KEYS)
        ok = True
        ends = []
        for key in ("first", "last"):
            value = item.get(key)
            if not isinstance(value, str):
                chk.add(f"{loc}.{key}", f"must be a sub-task name, got {_fmt(value)}")
                ok = False
            elif value not in index:
                chk.add(f"{loc}.{key}", f"unknown sub-task {value!r}")
                ok = False
            ends.append(value)
        lo = item.get("min_repeats", 1)
        hi = item.get("max_repeats")
        if not _is_int(lo) or lo < 1:
            chk.add(f"{loc}.min_repeats", f"must be an integer >= 1, got {_fmt(lo)}")
            ok = False
        if hi is not None and (not _is_int(hi) or hi < 1):
            chk.add(f"{loc}.max_repeats", f"must be an integer >= 1, got {_fmt(hi)}")
            ok = False
        if ok and hi is not None and lo > hi:
            chk.add(loc, f"min_repeats {lo} > max_repeats {hi}")
            ok = False
        if not ok:
            continue
        a, b = index[ends[0]], index[ends[1]]
        if a > b:
            chk.add(loc, f"first {ends[0]!r} comes after last {ends[1]!r} in the habitual order")
            continue
        if b == len(order) - 1 and hi is None:
            chk.add(
                loc,
                f"loop {ends[0]!r}..{ends[1]!r} has no exit: it ends the ADL and has no "
                "max_repeats",
            )
            continue
        loops.append((a, b, Loop(ends[0], ends[1], lo, hi), loc))
    loops.sort(key=lambda t: (t[0], t[1]))
    kept: list[Loop] = []
    prev: tuple[int, int, Loop, str] | None = None
    for item in loops:
        if prev is not None and item[0] <= prev[1]:
            chk.add(
                item[3],
                f"loop {item[2].first!r}..{item[2].last!r} overlaps loop "
                f"{prev[2].first!r}..{prev[2].last!r}",
            )
            continue
        kept.append(item[2])
        prev = item
    return tuple(kept)


def _parse(data: object) -> tuple[str, str, tuple[str, ...], str, dict[str, _ADL], list[str]]:
    chk = _Checker()
    if not isinstance(data, Mapping):
        chk.add("profile", f"must be a table, got {_type_name(data)}")
        return "", "", (), "", {}, chk.problems
    chk.unknown_keys("profile", data, _TOP_KEYS)
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        chk.add("name", f"must be a non-empty string, got {_fmt(name)}")
        name = ""
    description = chk.text("profile", data, "description")

    vocabulary: set[str] | None = None
    actuations: list[str] = []
    raw_acts = data.get("actuations")
    if not isinstance(raw_acts, list) or not raw_acts:
        chk.add("actuations", f"must be a non-empty array of names, got {_fmt(raw_acts)}")
    else:
        vocabulary = set()
        for i, a in enumerate(raw_acts):
            a = chk.name(f"actuations[{i}]", a, "actuation")
            if a is None:
                continue
            if a in vocabulary:
                chk.add(f"actuations[{i}]", f"duplicate actuation {a!r}")
                continue
            vocabulary.add(a)
            actuations.append(a)

    safe = data.get("safe_actuation")
    if not isinstance(safe, str):
        chk.add("safe_actuation", f"must be an actuation name, got {_fmt(safe)}")
        safe = ""
    elif vocabulary is not None and safe not in vocabulary:
        chk.add("safe_actuation", f"{safe!r} is not in the actuation vocabulary")

    adls: dict[str, _ADL] = {}
    raw_adls = data.get("adl")
    if not isinstance(raw_adls, list) or not raw_adls:
        chk.add("adl", f"must be a non-empty array of tables ([[adl]]), got {_fmt(raw_adls)}")
        raw_adls = []
    for i, raw in enumerate(raw_adls):
        if not isinstance(raw, Mapping):
            chk.add(f"adl[{i}]", f"must be a table, got {_type_name(raw)}")
            continue
        adl_name = chk.name(f"adl[{i}].name", raw.get("name"), "ADL name")
        where = f"adl.{adl_name}" if adl_name else f"adl[{i}]"
        if adl_name is not None and adl_name in adls:
            chk.add(f"adl[{i}].name", f"duplicate ADL {adl_name!r}")
            adl_name = None
        chk.unknown_keys(where, raw, _ADL_KEYS)
        adl_desc = chk.text(where, raw, "description")
        raw_subs = raw.get("subtask")
        specs: list[SubtaskSpec] = []
        seen: set[str] = set()
        complete = True
        if not isinstance(raw_subs, list) or not raw_subs:
            chk.add(f"{where}.subtask", "an ADL needs at least one sub-task ([[adl.subtask]])")
            raw_subs = []
            complete = False
        for k, raw_sub in enumerate(raw_subs):
            spec = _check_subtask(chk, where, k, raw_sub, vocabulary)
            sub_name = raw_sub.get("name") if isinstance(raw_sub, Mapping) else None
            if isinstance(sub_name, str) and sub_name in seen:
                chk.add(f"{where}.subtask[{k}].name", f"duplicate sub-task {sub_name!r}")
                complete = False
                continue
            if isinstance(sub_name, str):
                seen.add(sub_name)
            if spec is None:
                complete = False
            else:
                specs.append(spec)
        order = [
            s.get("name")
            for s in raw_subs
            if isinstance(s, Mapping) and isinstance(s.get("name"), str)
        ]
        # Loops are checked against every named sub-task, even if one of them had other problems,
        # so that all problems are reported in one go.
        loops = _check_loops(chk, where, raw.get("loop", []), list(dict.fromkeys(order)))
        if adl_name is not None and complete:
            adls[adl_name] = _ADL(
                name=adl_name,
                description=adl_desc,
                subtasks=tuple(specs),
                loops=loops,
                index=MappingProxyType({s.name: k for k, s in enumerate(specs)}),
            )
    return name, description, tuple(actuations), safe, adls, chk.problems


class Profile:
    """A user's profile: ADLs, sub-tasks in habitual order, loops and the actuation mapping.

    Build one with :meth:`load` (a TOML file), :meth:`loads` (TOML text) or :meth:`from_dict`
    (plain data as returned by :meth:`to_dict`). Every constructor validates the whole profile and
    raises :class:`~shared_control.errors.ProfileError` listing every problem with its location.
    Profiles are immutable.
    """

    def __init__(self, data: Mapping[str, Any], source: str | None = None) -> None:
        name, description, actuations, safe, adls, problems = _parse(data)
        if problems:
            raise ProfileError(problems, source=source)
        self._name = name
        self._description = description
        self._actuations = actuations
        self._safe = safe
        self._adls = adls
        self.source = source

    # -- constructors ------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str | None = None) -> Profile:
        """Build a profile from plain data (the TOML document as a dict).

        Raises
        ------
        ProfileError
            Listing every problem found, each with its location.
        """
        return cls(data, source=source)

    @classmethod
    def loads(cls, text: str | bytes, source: str | None = None) -> Profile:
        """Parse a profile from TOML text (``str`` or UTF-8 ``bytes``)."""
        if isinstance(text, bytes | bytearray):
            try:
                text = bytes(text).decode("utf-8")
            except UnicodeDecodeError as exc:
                raise ProfileError(f"not UTF-8 text: {exc}", source=source) from None
        if not isinstance(text, str):
            raise ProfileError(f"expected TOML text, got {_type_name(text)}", source=source)
        try:
            data = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, RecursionError, ValueError) as exc:
            raise ProfileError(f"invalid TOML: {exc}", source=source) from None
        return cls(data, source=source)

    @classmethod
    def load(cls, path: str | Path) -> Profile:
        """Read and validate a profile TOML file.

        Raises
        ------
        ProfileError
            If the file cannot be read, is not TOML, or the profile is inconsistent; the message
            names the file and lists every problem with its location.
        """
        source = str(path)
        try:
            raw = Path(path).read_bytes()
        except OSError as exc:
            reason = exc.strerror or str(exc)
            raise ProfileError(f"cannot read profile: {reason}", source=source) from None
        return cls.loads(raw, source=source)

    # -- plain data --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The profile as plain data, in the canonical TOML layout.

        ``Profile.from_dict(p.to_dict())`` equals ``p``, and a canonical file (such as
        ``paper.toml``) parses to exactly this dict.
        """
        out: dict[str, Any] = {"name": self._name}
        if self._description:
            out["description"] = self._description
        out["actuations"] = list(self._actuations)
        out["safe_actuation"] = self._safe
        adls = []
        for adl in self._adls.values():
            entry: dict[str, Any] = {"name": adl.name}
            if adl.description:
                entry["description"] = adl.description
            subs = []
            for s in adl.subtasks:
                sub: dict[str, Any] = {"name": s.name}
                if s.description:
                    sub["description"] = s.description
                sub["force_independent"] = s.force_independent
                if s.force_independent:
                    sub["actuation"] = s.actuations[FORCE_STATES[0]]
                else:
                    sub["actuation"] = {f: s.actuations[f] for f in FORCE_STATES}
                if s.hints:
                    sub["hints"] = dict(s.hints)
                subs.append(sub)
            entry["subtask"] = subs
            if adl.loops:
                loops = []
                for lp in adl.loops:
                    d: dict[str, Any] = {
                        "first": lp.first,
                        "last": lp.last,
                        "min_repeats": lp.min_repeats,
                    }
                    if lp.max_repeats is not None:
                        d["max_repeats"] = lp.max_repeats
                    loops.append(d)
                entry["loop"] = loops
            adls.append(entry)
        out["adl"] = adls
        return out

    def __reduce__(self):
        # Pickle / deepcopy through the plain-data form (validated again on the way back).
        return (_profile_from_state, (self.to_dict(), self.source))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Profile):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"Profile(name={self._name!r}, adls={len(self._adls)}, "
            f"subtasks={self.n_subtasks}, actuations={len(self._actuations)})"
        )

    # -- accessors ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """Profile name."""
        return self._name

    @property
    def description(self) -> str:
        """Free-text description (may be empty)."""
        return self._description

    @property
    def actuations(self) -> tuple[str, ...]:
        """The actuation vocabulary, in file order."""
        return self._actuations

    @property
    def safe_actuation(self) -> str:
        """The actuation used on faults and low confidence (one of :attr:`actuations`)."""
        return self._safe

    @property
    def adls(self) -> tuple[str, ...]:
        """ADL names in file order."""
        return tuple(self._adls)

    @property
    def n_subtasks(self) -> int:
        """Number of distinct (ADL, sub-task) pairs."""
        return sum(len(a.subtasks) for a in self._adls.values())

    @property
    def n_force_independent(self) -> int:
        """Number of force-independent (ADL, sub-task) pairs."""
        return sum(s.force_independent for a in self._adls.values() for s in a.subtasks)

    def _adl(self, adl: str) -> _ADL:
        try:
            return self._adls[adl]
        except (KeyError, TypeError):
            raise UnknownLabelError(
                f"unknown ADL {adl!r} in profile {self._name!r}; known: {', '.join(self._adls)}"
            ) from None

    def subtask_spec(self, adl: str, subtask: str) -> SubtaskSpec:
        """The :class:`SubtaskSpec` of ``subtask`` in ``adl``.

        Raises
        ------
        UnknownLabelError
            If the ADL or the sub-task is not in the profile.
        """
        a = self._adl(adl)
        try:
            return a.subtasks[a.index[subtask]]
        except (KeyError, TypeError):
            raise UnknownLabelError(
                f"unknown sub-task {subtask!r} of ADL {adl!r}; known: "
                f"{', '.join(s.name for s in a.subtasks)}"
            ) from None

    def subtasks(self, adl: str) -> tuple[str, ...]:
        """Distinct sub-task names of ``adl`` in habitual order."""
        return tuple(s.name for s in self._adl(adl).subtasks)

    def is_force_independent(self, adl: str, subtask: str) -> bool:
        """Whether the sub-task's actuation is the same in every force state."""
        return self.subtask_spec(adl, subtask).force_independent

    def actuation(self, adl: str, subtask: str, force_state: str) -> str:
        """The actuation for (ADL, sub-task, force state).

        Raises
        ------
        UnknownLabelError
            If the ADL, sub-task or force state is unknown.
        """
        spec = self.subtask_spec(adl, subtask)
        try:
            return spec.actuations[force_state]
        except (KeyError, TypeError):
            raise UnknownLabelError(
                f"unknown force state {force_state!r}; known: {', '.join(FORCE_STATES)}"
            ) from None

    def loops(self, adl: str) -> tuple[Loop, ...]:
        """The recurrent loops of ``adl``, in habitual order."""
        return self._adl(adl).loops

    def items(self) -> Iterator[tuple[str, str, str, str]]:
        """Every ``(adl, subtask, force_state, actuation)``, ADLs and sub-tasks in file order.

        Yields ``4 * n_subtasks`` items (300 for ``paper.toml``), force-independent sub-tasks
        included with their single actuation repeated.
        """
        for adl in self._adls.values():
            for s in adl.subtasks:
                for f in FORCE_STATES:
                    yield adl.name, s.name, f, s.actuations[f]

    def _resolve_repeats(self, adl: str, repeats: Mapping | None) -> list[int]:
        loops = self._adl(adl).loops
        counts = [lp.min_repeats for lp in loops]
        for key, n in (repeats or {}).items():
            if isinstance(key, Loop):
                if key not in loops:
                    raise UnknownLabelError(f"{key} is not a loop of ADL {adl!r}; loops: {loops}")
                k = loops.index(key)
            elif _is_int(key) and 0 <= key < len(loops):
                k = key
            else:
                raise UnknownLabelError(
                    f"unknown loop {key!r} of ADL {adl!r}; "
                    f"give a Loop or an index 0..{len(loops) - 1}"
                )
            lp = loops[k]
            if (
                not _is_int(n)
                or n < lp.min_repeats
                or (lp.max_repeats is not None and n > lp.max_repeats)
            ):
                hi = "inf" if lp.max_repeats is None else lp.max_repeats
                raise ValueError(
                    f"repeats for loop {lp.first!r}..{lp.last!r} of {adl!r} must be an integer in "
                    f"[{lp.min_repeats}, {hi}], got {n!r}"
                )
            counts[k] = int(n)
        return counts

    def habitual_segments(
        self, adl: str, repeats: Mapping[Loop | int, int] | None = None
    ) -> list[tuple[str, bool]]:
        """The full segment sequence of ``adl`` with each segment's ``last_rep`` flag.

        Parameters
        ----------
        adl : str
            ADL name.
        repeats : mapping, optional
            Loop (a :class:`Loop` of this ADL or its index in :meth:`loops`) -> number of
            repetitions. Loops not given repeat ``min_repeats`` times.

        Returns
        -------
        list of (str, bool)
            One ``(sub-task, last_rep)`` per segment; ``last_rep`` is True for the segments of the
            last repetition of a loop and False outside loops.
        """
        a = self._adl(adl)
        counts = self._resolve_repeats(adl, repeats)
        names = [s.name for s in a.subtasks]
        spans = {
            a.index[lp.first]: (a.index[lp.last], n) for lp, n in zip(a.loops, counts, strict=True)
        }
        out: list[tuple[str, bool]] = []
        k = 0
        while k < len(names):
            if k in spans:
                end, n = spans[k]
                run = names[k : end + 1]
                for r in range(n):
                    out.extend((s, r == n - 1) for s in run)
                k = end + 1
            else:
                out.append((names[k], False))
                k += 1
        return out

    def habitual_order(
        self, adl: str, repeats: Mapping[Loop | int, int] | None = None
    ) -> list[str]:
        """The full segment sequence of ``adl`` with loops expanded (see :meth:`habitual_segments`).

        >>> p = default_profile()
        >>> p.habitual_order("open_jar", {0: 2})[6:12]
        ['grasp_cap', 'untwist', 'realign', 'untwist', 'realign', 'place_cap']
        """
        return [s for s, _ in self.habitual_segments(adl, repeats)]


def _profile_from_state(data: dict[str, Any], source: str | None) -> Profile:
    return Profile.from_dict(data, source=source)


def default_profile() -> Profile:
    """The bundled profile of the paper (``PAPER_PROFILE_PATH``)."""
    return Profile.load(PAPER_PROFILE_PATH)
