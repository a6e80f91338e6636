"""Validation of a profile's plain data (the parsed TOML) into its immutable parts.

:func:`parse` checks a whole profile dict and returns its parts together with *every* problem
found, each with its location (``adl.open_jar.subtask.untwist: ...``), so that one
:class:`~shared_control.errors.ProfileError` can list them all. The size limits a profile must
respect (:data:`PROFILE_LIMITS`) are checked before anything large is built.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from shared_control.data._vocabulary import FORCE_STATES, HINT_MOTIONS, HINT_POSTURES

__all__ = ["PROFILE_LIMITS", "AdlSpec", "Loop", "SubtaskSpec", "is_int", "parse", "type_name"]

#: What a profile may declare at most (documented in ``profiles/README.md``). The limits are far
#: above any real hand fitting (``paper.toml``: 6 ADLs, at most 14 sub-tasks, 19 actuations,
#: loops of at most 8 repetitions, names of at most 23 characters) and keep every layer's tables
#: small; a profile beyond them is refused before anything is built from it.
PROFILE_LIMITS: Mapping[str, int] = MappingProxyType({
    "file_bytes": 1_000_000,  # TOML text
    "adls": 64,
    "subtasks_per_adl": 100,  # also the most loops an ADL may list
    "actuations": 256,
    "repeats": 100,  # min_repeats and max_repeats of a loop
    "name_length": 64,  # ADL, sub-task and actuation names (characters)
    "text_length": 2_000,  # profile name, descriptions, string hint values (characters)
    "hints_per_subtask": 32,
    "duration_s": 60,  # the duration_s hint (seconds)
})

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_TOP_KEYS = {"name", "description", "actuations", "safe_actuation", "rest_actuation", "adl"}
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
class AdlSpec:
    """One checked ADL: its sub-tasks in habitual order, loops and name -> position index."""

    name: str
    description: str
    subtasks: tuple[SubtaskSpec, ...]
    loops: tuple[Loop, ...]
    index: Mapping[str, int]


def is_int(value: object) -> bool:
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


def type_name(value: object) -> str:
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
            self.add(where, f"{what} must be a string, got {type_name(value)} {_fmt(value)}")
            return None
        if self.too_long(where, value, "name_length"):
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
            self.add(f"{where}.{key}", f"must be a string, got {type_name(value)}")
            return ""
        if self.too_long(f"{where}.{key}", value):
            return ""
        return value

    def too_long(self, where: str, text: str, limit: str = "text_length") -> bool:
        """Report (and return True) when ``text`` has more than ``PROFILE_LIMITS[limit]`` chars."""
        if len(text) <= PROFILE_LIMITS[limit]:
            return False
        self.add(where, f"{_fmt(text)} has {len(text)} characters, at most "
                 f"{PROFILE_LIMITS[limit]} allowed")
        return True

    def too_many(self, where: str, items: list, limit: str, what: str) -> bool:
        """Report (and return True) when ``items`` has more than ``PROFILE_LIMITS[limit]`` items."""
        if len(items) <= PROFILE_LIMITS[limit]:
            return False
        self.add(where, f"{len(items)} {what}, at most {PROFILE_LIMITS[limit]} allowed")
        return True


def _check_hints(chk: _Checker, where: str, hints: object) -> dict[str, Any]:
    if not isinstance(hints, Mapping):
        chk.add(where, f"must be a table, got {type_name(hints)}")
        return {}
    if chk.too_many(where, list(hints), "hints_per_subtask", "hints"):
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
            if not _is_number(value) or not 0.0 < float(value) <= PROFILE_LIMITS["duration_s"]:
                top = PROFILE_LIMITS["duration_s"]
                chk.add(loc, f"must be a number of seconds in (0, {top}], got {_fmt(value)}")
                continue
        elif isinstance(value, str) and chk.too_long(loc, value):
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
        chk.add(f"{adl_where}.subtask[{i}]", f"must be a table, got {type_name(raw)}")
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
            chk.add(loc, f"actuation must be a string, got {type_name(value)} {_fmt(value)}")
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
            f"got {type_name(act)}",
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
        chk.add(f"{where}.loop", f"must be an array of tables, got {type_name(raw)}")
        return ()
    if chk.too_many(f"{where}.loop", raw, "subtasks_per_adl", "loops"):
        return ()
    index = {name: k for k, name in enumerate(order)}
    loops: list[tuple[int, int, Loop, str]] = []
    for j, item in enumerate(raw):
        loc = f"{where}.loop[{j}]"
        if not isinstance(item, Mapping):
            chk.add(loc, f"must be a table, got {type_name(item)}")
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
        if not is_int(lo) or lo < 1:
            chk.add(f"{loc}.min_repeats", f"must be an integer >= 1, got {_fmt(lo)}")
            ok = False
        if hi is not None and (not is_int(hi) or hi < 1):
            chk.add(f"{loc}.max_repeats", f"must be an integer >= 1, got {_fmt(hi)}")
            ok = False
        for key, value in (("min_repeats", lo), ("max_repeats", hi)):
            if ok and value is not None and value > PROFILE_LIMITS["repeats"]:
                chk.add(f"{loc}.{key}", f"{value} repetitions, at most {PROFILE_LIMITS['repeats']} "
                        "allowed")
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


def parse(
    data: object,
) -> tuple[str, str, tuple[str, ...], str, str | None, dict[str, AdlSpec], list[str]]:
    chk = _Checker()
    if not isinstance(data, Mapping):
        chk.add("profile", f"must be a table, got {type_name(data)}")
        return "", "", (), "", None, {}, chk.problems
    chk.unknown_keys("profile", data, _TOP_KEYS)
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        chk.add("name", f"must be a non-empty string, got {_fmt(name)}")
        name = ""
    elif chk.too_long("name", name):
        name = ""
    description = chk.text("profile", data, "description")

    vocabulary: set[str] | None = None
    actuations: list[str] = []
    raw_acts = data.get("actuations")
    if not isinstance(raw_acts, list) or not raw_acts:
        chk.add("actuations", f"must be a non-empty array of names, got {_fmt(raw_acts)}")
    elif chk.too_many("actuations", raw_acts, "actuations", "actuations"):
        pass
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

    # Optional: what the hand does between activities (empty hand, at rest).
    rest = data.get("rest_actuation")
    if rest is not None:
        if not isinstance(rest, str):
            chk.add("rest_actuation", f"must be an actuation name, got {_fmt(rest)}")
            rest = None
        elif vocabulary is not None and rest not in vocabulary:
            chk.add("rest_actuation", f"{rest!r} is not in the actuation vocabulary")

    adls: dict[str, AdlSpec] = {}
    raw_adls = data.get("adl")
    if not isinstance(raw_adls, list) or not raw_adls:
        chk.add("adl", f"must be a non-empty array of tables ([[adl]]), got {_fmt(raw_adls)}")
        raw_adls = []
    elif chk.too_many("adl", raw_adls, "adls", "ADLs"):
        raw_adls = []
    for i, raw in enumerate(raw_adls):
        if not isinstance(raw, Mapping):
            chk.add(f"adl[{i}]", f"must be a table, got {type_name(raw)}")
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
            chk.add(f"{where}.subtask", "an ADL needs at least two sub-tasks ([[adl.subtask]])")
            raw_subs = []
            complete = False
        elif chk.too_many(f"{where}.subtask", raw_subs, "subtasks_per_adl", "sub-tasks"):
            raw_subs = []
            complete = False
        elif len(raw_subs) == 1:
            # One sub-task leaves nothing to predict or recognise (every layer needs two labels).
            chk.add(f"{where}.subtask", "has a single sub-task; an ADL needs at least two")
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
            adls[adl_name] = AdlSpec(
                name=adl_name,
                description=adl_desc,
                subtasks=tuple(specs),
                loops=loops,
                index=MappingProxyType({s.name: k for k, s in enumerate(specs)}),
            )
    return name, description, tuple(actuations), safe, rest, adls, chk.problems
