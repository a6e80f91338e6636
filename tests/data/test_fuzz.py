"""Fuzz tests: damaged profiles and dataset files end in the project's own errors, never in
another exception, a hang or silently different data."""

from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared_control.data import PAPER_PROFILE_PATH, Dataset, Profile, Trial, default_profile
from shared_control.errors import SharedControlError

FUZZ = settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

PAPER_BYTES = PAPER_PROFILE_PATH.read_bytes()
PAPER_DICT = default_profile().to_dict()


def _paths(obj, prefix=()):
    """Every key path into nested dicts / lists."""
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, (*prefix, i))
    return out


PATHS = _paths(PAPER_DICT)

values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.sampled_from(["hold", "open_jar", "untwist", "touch", "Bad Name", ""]),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=6,
)


def corrupt(data: bytes, edits: list[tuple[float, int]], cut: float | None) -> bytes:
    b = bytearray(data)
    for where, byte in edits:
        b[min(int(where * len(b)), len(b) - 1)] = byte
    if cut is not None:
        b = b[: int(cut * len(b))]
    return bytes(b)


edits = st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)), max_size=8)
cuts = st.none() | st.floats(0, 1)


@FUZZ
@given(edits=edits, cut=cuts)
def test_profile_bytes_corruption(edits, cut):
    data = corrupt(PAPER_BYTES, edits, cut)
    try:
        p = Profile.loads(data)
    except SharedControlError:
        return
    assert isinstance(p, Profile) and p.n_subtasks >= 1


@FUZZ
@given(paths=st.lists(st.sampled_from(PATHS), min_size=1, max_size=3),
       new=st.lists(values, min_size=3, max_size=3), delete=st.booleans())  # fmt: skip
def test_profile_dict_mutation(paths, new, delete):
    d = copy.deepcopy(PAPER_DICT)
    for path, value in zip(paths, new, strict=False):
        parent = d
        try:
            for key in path[:-1]:
                parent = parent[key]
            if delete and isinstance(parent, dict):
                parent.pop(path[-1], None)
            else:
                parent[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed this path
    try:
        p = Profile.from_dict(d)
    except SharedControlError as exc:
        assert str(exc)
        return
    # Accepted: it must be self-consistent and round-trip.
    assert Profile.from_dict(p.to_dict()) == p
    assert len(list(p.items())) == 4 * p.n_subtasks


@FUZZ
@given(edits=edits, cut=cuts)
def test_profile_file_corruption(tmp_path, edits, cut):
    path = tmp_path / "p.toml"
    path.write_bytes(corrupt(PAPER_BYTES, edits, cut))
    try:
        Profile.load(path)
    except SharedControlError as exc:
        assert str(path) in str(exc)


def _small_dataset() -> Dataset:
    profile = default_profile()
    rng = np.random.default_rng(1)
    trials = []
    for k, adl in enumerate(("open_jar", "comb_hair")):
        segs = profile.habitual_segments(adl)
        labels = [s for s, _ in segs for _ in range(2)]
        reps = [r for _, r in segs for _ in range(2)]
        n = len(labels)
        trials.append(Trial("s1", adl, k, rng.random((n, 4)), rng.normal(size=(n, 3)), labels,
                            np.repeat(np.arange(len(segs)), 2),
                            np.array(["no_contact", "touch", "slipping", "gripping"])[
                                np.arange(n) % 4], reps,
                            raw_emg=rng.normal(size=(3 * n, 4)), raw_rate_hz=60.0))  # fmt: skip
    return Dataset(trials, profile=profile, meta={"seed": 1})


@pytest.fixture(scope="module")
def saved():
    ds = _small_dataset()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.h5"
        ds.save(path)
        yield ds, path.read_bytes()


@FUZZ
@given(edits=edits, cut=cuts)
def test_dataset_file_corruption(saved, tmp_path, edits, cut):
    original, data = saved
    path = tmp_path / "d.h5"
    path.write_bytes(corrupt(data, edits, cut))
    try:
        back = Dataset.load(path)
    except SharedControlError as exc:
        assert str(path) in str(exc)
        return
    # Checksums: anything that loads must be exactly what was saved.
    assert back.trials == original.trials
    assert back.profile == original.profile and back.meta == original.meta


@FUZZ
@given(start=st.floats(0, 1), block=st.binary(min_size=1, max_size=64))
def test_dataset_block_overwrite(saved, tmp_path, start, block):
    original, data = saved
    b = bytearray(data)
    at = int(start * (len(b) - 1))
    b[at : at + len(block)] = block
    path = tmp_path / "d.h5"
    path.write_bytes(bytes(b))
    try:
        back = Dataset.load(path)
    except SharedControlError:
        return
    assert back.trials == original.trials


def test_fuzz_inputs_are_really_damaged(saved):
    """Guard against a fuzz harness that never changes anything."""
    _, data = saved
    assert corrupt(data, [(0.0, data[0] ^ 0xFF)], None) != data
    assert len(corrupt(data, [], 0.5)) == len(data) // 2
    assert not math.isclose(len(PATHS), 0)


CORPUS = (
    b'{"trial": "s1/open_jar/0", "subject": "s1", "activity": "open_jar", '
    b'"segments": [["reach_jar", 3], ["grasp_jar", 2]]}\n'
    b'\n{"trial": "s1/comb_hair/0", "subject": "s1", "activity": "comb_hair", '
    b'"segments": [["comb_through", 1]]}\r\n'
)


@FUZZ
@given(edits=edits, cut=cuts)
def test_sequence_corpus_corruption(tmp_path, edits, cut):
    from shared_control.data import load_sequences

    path = tmp_path / "c.jsonl"
    path.write_bytes(corrupt(CORPUS, edits, cut))
    try:
        out = load_sequences(path)
    except SharedControlError as exc:
        assert str(path) in str(exc) and "line " in str(exc)
        return
    assert all(isinstance(adl, str) and adl and labels for adl, labels in out)
