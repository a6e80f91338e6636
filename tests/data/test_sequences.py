"""Tests of sequence corpora (JSON Lines) and their agreement with Dataset.sequences()."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shared_control.data import Dataset, Trial, default_profile, load_sequences, save_sequences
from shared_control.errors import DataFormatError


def line(**obj) -> str:
    base = {"trial": "t0", "subject": "s1", "activity": "open_jar",
            "segments": [["reach_jar", 3], ["grasp_jar", 2]]}  # fmt: skip
    base.update(obj)
    return json.dumps(base)


def test_load_sequences(tmp_path):
    path = tmp_path / "c.jsonl"
    path.write_text(
        line() + "\n\n" + line(activity="comb_hair", segments=[["comb_through", 1]] * 3) + "\n"
    )
    assert load_sequences(path) == [
        ("open_jar", ["reach_jar", "grasp_jar"]),
        ("comb_hair", ["comb_through"] * 3),
    ]


def test_round_trip_with_dataset(tmp_path):
    profile = default_profile()
    trials = []
    for k, adl in enumerate(profile.adls):
        segs = profile.habitual_segments(adl)
        n = 2 * len(segs)
        labels = [s for s, _ in segs for _ in range(2)]
        reps = [r for _, r in segs for _ in range(2)]
        trials.append(Trial("s1", adl, k, np.ones((n, 2)), np.zeros((n, 3)), labels,
                            np.repeat(np.arange(len(segs)), 2), ["touch"] * n, reps))  # fmt: skip
    ds = Dataset(trials, profile=profile)
    save_sequences(ds, tmp_path / "c.jsonl")
    assert load_sequences(tmp_path / "c.jsonl") == ds.sequences()
    first = json.loads((tmp_path / "c.jsonl").read_text().splitlines()[0])
    assert first["trial"] == "s1/open_jar/0" and first["segments"][0] == ["reach_jar", 2]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "expected a JSON object"),
        (line(activity=""), "'activity' must be a non-empty string"),
        (line(subject=3), "'subject' must be a non-empty string"),
        (line(trial=None), "'trial' must be a non-empty string"),
        (line(segments=[]), "'segments' must be a non-empty array"),
        (line(segments="reach"), "'segments' must be a non-empty array"),
        (line(segments=[["reach_jar", 0]]), "segments[0]"),
        (line(segments=[["reach_jar", 2], ["x", 1.5]]), "segments[1]"),
        (line(segments=[["reach_jar", True]]), "segments[0]"),
        (line(segments=[[3, 2]]), "segments[0]"),
        (line(segments=[["a", 2, 3]]), "segments[0]"),
    ],
)
def test_bad_lines_name_the_line(tmp_path, text, message):
    path = tmp_path / "c.jsonl"
    path.write_text(line() + "\n" + line() + "\n\n" + text + "\n")
    with pytest.raises(DataFormatError) as info:
        load_sequences(path)
    msg = str(info.value)
    assert "line 4" in msg and message in msg and str(path) in msg, msg


def test_unreadable_corpus(tmp_path):
    with pytest.raises(DataFormatError, match="cannot read"):
        load_sequences(tmp_path / "missing.jsonl")
    (tmp_path / "b.jsonl").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(DataFormatError, match="UTF-8"):
        load_sequences(tmp_path / "b.jsonl")
    (tmp_path / "e.jsonl").write_text("\n\n")
    assert load_sequences(tmp_path / "e.jsonl") == []
