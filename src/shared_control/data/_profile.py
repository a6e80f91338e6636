"""The user's profile: ADLs, their sub-tasks, recurrent loops and the actuation mapping.

A profile is what a prosthetist sets up once when the hand is fitted (the paper, Sec. V): for each
activity of daily living (ADL) the sub-tasks in their habitual order, which runs of sub-tasks repeat
(untwisting a jar cap, comb strokes), which sub-tasks are force-independent, and the actuation the
hand should perform for each (ADL, sub-task, force state). Profiles are TOML files; the format is
documented in ``profiles/README.md``.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from shared_control._numbers import check_number
from shared_control.data._profile_parse import (
    PROFILE_LIMITS,
    AdlSpec,
    Loop,
    SubtaskSpec,
    is_int,
    parse,
    type_name,
)
from shared_control.data._vocabulary import FORCE_STATES, HINT_MOTIONS, HINT_POSTURES
from shared_control.errors import ProfileError, UnknownLabelError
from shared_control.state import read_regular

__all__ = [
    "FORCE_STATES",
    "HINT_MOTIONS",
    "HINT_POSTURES",
    "PAPER_PROFILE_PATH",
    "PROFILE_LIMITS",
    "Loop",
    "Profile",
    "SubtaskSpec",
    "default_profile",
]

#: The bundled profile of the paper (6 ADLs, 75 sub-tasks, 22 force-independent, 19 actuations).
PAPER_PROFILE_PATH: Path = Path(__file__).resolve().parent / "profiles" / "paper.toml"


class Profile:
    """A user's profile: ADLs, sub-tasks in habitual order, loops and the actuation mapping.

    Build one with :meth:`load` (a TOML file), :meth:`loads` (TOML text) or :meth:`from_dict`
    (plain data as returned by :meth:`to_dict`). Every constructor validates the whole profile and
    raises :class:`~shared_control.errors.ProfileError` listing every problem with its location.
    Profiles are immutable.
    """

    def __init__(self, data: Mapping[str, Any], source: str | None = None) -> None:
        name, description, actuations, safe, rest, adls, problems = parse(data)
        if problems:
            raise ProfileError(problems, source=source)
        self._name = name
        self._description = description
        self._actuations = actuations
        self._safe = safe
        self._rest = rest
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
            raise ProfileError(f"expected TOML text, got {type_name(text)}", source=source)
        # Editors on Windows start UTF-8 files with a byte-order mark, which TOML does not
        # allow; it carries no content, so it is dropped rather than refused.
        text = text.removeprefix("\ufeff")
        _check_size(len(text), source)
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
            # a FIFO or a device is refused, never read (it could block forever)
            raw = read_regular(path, PROFILE_LIMITS["file_bytes"], label="",
                               error=lambda m: ProfileError(m, source=source))
        except OSError as exc:
            reason = exc.strerror or str(exc)
            raise ProfileError(f"cannot read profile: {reason}", source=source) from None
        _check_size(len(raw), source)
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
        if self._rest is not None:
            out["rest_actuation"] = self._rest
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
    def rest_actuation(self) -> str:
        """What the hand does between activities, empty and at rest (one of :attr:`actuations`).

        The file's ``rest_actuation``; a profile without one rests in its
        :attr:`safe_actuation`.
        """
        return self._safe if self._rest is None else self._rest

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

    def _adl(self, adl: str) -> AdlSpec:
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
            elif is_int(key) and 0 <= key < len(loops):
                k = key
            else:
                raise UnknownLabelError(
                    f"unknown loop {key!r} of ADL {adl!r}; "
                    f"give a Loop or an index 0..{len(loops) - 1}"
                )
            lp = loops[k]
            counts[k] = check_number(n, f"repeats for loop {lp.first!r}..{lp.last!r} of {adl!r}",
                                     low=lp.min_repeats, high=lp.max_repeats, integer=True)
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


def _check_size(n: int, source: str | None) -> None:
    if n > PROFILE_LIMITS["file_bytes"]:
        raise ProfileError(
            f"profile text is larger than {PROFILE_LIMITS['file_bytes']:,} bytes (the limit)",
            source=source,
        )


def _profile_from_state(data: dict[str, Any], source: str | None) -> Profile:
    return Profile.from_dict(data, source=source)


def default_profile() -> Profile:
    """The bundled profile of the paper (``PAPER_PROFILE_PATH``)."""
    return Profile.load(PAPER_PROFILE_PATH)
