"""Checks of the inputs of :class:`~shared_control.intent.IntentModel` (sequences, indicators).

Training data that is malformed raises :class:`~shared_control.errors.DataFormatError` naming the
sequence and segment; a bad indicator value at prediction time raises ``ValueError``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from numbers import Integral, Real
from typing import Any

import numpy as np

from shared_control.errors import DataFormatError

__all__ = [
    "DURATION_MODELS",
    "MAX_SMOOTHING",
    "UNKNOWN_POLICIES",
    "check_indicator",
    "check_indicators",
    "check_sequences",
    "check_vocabulary",
]

#: Values of ``IntentModel(unknown_subtask=...)`` and ``IntentModel(duration_model=...)``.
UNKNOWN_POLICIES: tuple[str, ...] = ("prior", "raise")
DURATION_MODELS: tuple[str, ...] = ("empirical", "logistic")
#: Largest ``alpha`` and ``duration_penalty`` (pseudo-counts; larger ones only flatten tables).
MAX_SMOOTHING = 1e6


def check_indicator(value: Any, where: str) -> float | None:
    """``None`` (unknown), a hard 0/1 or a soft probability in [0, 1], as a float."""
    if value is None:
        return None
    if isinstance(value, bool | np.bool_):
        return float(value)
    if isinstance(value, Integral | np.integer):
        if int(value) in (0, 1):
            return float(value)
    elif isinstance(value, Real | np.floating):
        v = float(value)
        if 0.0 <= v <= 1.0:
            return v
    raise ValueError(
        f"{where}: indicator must be None, 0, 1 or a probability in [0, 1], got {value!r}"
    )


def check_sequences(sequences: Iterable[tuple[str, Sequence[str]]]) -> list[tuple[str, list[str]]]:
    if isinstance(sequences, str | bytes) or not isinstance(sequences, Iterable):
        raise DataFormatError("sequences must be an iterable of (adl, [sub-task, ...]) pairs")
    out = []
    for n, item in enumerate(sequences):
        try:
            adl, seq = item
        except (TypeError, ValueError):
            raise DataFormatError(
                f"sequence {n}: expected an (adl, [sub-task, ...]) pair, got {item!r:.80}"
            ) from None
        if not isinstance(adl, str) or not adl:
            raise DataFormatError(f"sequence {n}: the ADL must be a non-empty string, got {adl!r}")
        if isinstance(seq, str | bytes):
            raise DataFormatError(f"sequence {n} ({adl!r}): sub-tasks must be a list, not a string")
        seq = list(seq)
        if not seq:
            raise DataFormatError(f"sequence {n} ({adl!r}): has no segments")
        for t, lab in enumerate(seq):
            if not isinstance(lab, str) or not lab:
                raise DataFormatError(
                    f"sequence {n} ({adl!r}), segment {t}: sub-task must be a non-empty string, "
                    f"got {lab!r}"
                )
        out.append((str(adl), [str(s) for s in seq]))
    return out


def check_indicators(
    indicators: Iterable[Sequence[Any]], seqs: list[tuple[str, list[str]]], *, soft: bool = False
) -> list[list[Any]]:
    inds = list(indicators)
    if len(inds) != len(seqs):
        raise DataFormatError(
            f"indicators has {len(inds)} entries but there are {len(seqs)} sequences"
        )
    out = []
    for n, (ind, (adl, seq)) in enumerate(zip(inds, seqs, strict=True)):
        if isinstance(ind, str | bytes) or not isinstance(ind, Iterable):
            raise DataFormatError(f"indicators {n} ({adl!r}): must be a list of 0/1 per segment")
        ind = list(ind)
        if len(ind) != len(seq):
            raise DataFormatError(
                f"indicators {n} ({adl!r}): {len(ind)} values for {len(seq)} segments"
            )
        for t, v in enumerate(ind):
            if soft:
                try:
                    check_indicator(v, "")
                except ValueError:
                    raise DataFormatError(
                        f"indicators {n} ({adl!r}), segment {t}: expected None, 0, 1 or a "
                        f"probability, got {v!r}"
                    ) from None
            elif isinstance(v, bool | np.bool_) or (
                isinstance(v, Integral | np.integer) and int(v) in (0, 1)
            ):
                continue
            else:
                raise DataFormatError(
                    f"indicators {n} ({adl!r}), segment {t}: expected 0 or 1, got {v!r}"
                )
        out.append([v if v is None or soft else int(v) for v in ind])
    return out


def check_vocabulary(labels: Mapping[str, Sequence[str]] | None) -> dict[str, tuple[str, ...]]:
    if labels is None:
        return {}
    if not isinstance(labels, Mapping):
        raise DataFormatError("labels must map each ADL to its list of sub-task labels")
    out = {}
    for adl, labs in labels.items():
        if isinstance(labs, str | bytes):
            raise DataFormatError(f"labels[{adl!r}]: must be a list of sub-task names")
        labs = tuple(labs)
        if not labs or not all(isinstance(s, str) and s for s in labs):
            raise DataFormatError(f"labels[{adl!r}]: must be a non-empty list of non-empty strings")
        if len(set(labs)) != len(labs):
            raise DataFormatError(f"labels[{adl!r}]: has duplicate sub-task names")
        out[str(adl)] = labs
    return out
