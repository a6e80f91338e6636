"""Tests of shared_control.state: validation helpers and the saved-state container.

Faults covered (issue 15): planted symlinks, kill -9 during a save, concurrent writers, umask,
silent clobbering, tampered/truncated/extra files, zip bombs, deep JSON, unsupported versions.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared_control import state
from shared_control.errors import ModelFormatError, OutputExistsError, SharedControlError
from shared_control.state import (
    _container,
    atomic_write_bytes,
    atomic_writer,
    check_array,
    check_field,
    check_keys,
    check_target,
    check_type,
    load_state,
    nest,
    read_kind,
    read_provenance,
    save_state,
    unnest,
)

META = {"type": "Toy", "version": 1, "dim": 64, "labels": ["a", "b"], "scale": 0.5}


def arrays(gen: int = 0) -> dict[str, np.ndarray]:
    return {
        "w": np.full((3, 4), float(gen)),
        "bits": np.arange(5, dtype=np.uint64),
        "hdc/proto": np.ones((2, 2), dtype=np.int8),
        "flag": np.array(True),
        "empty": np.zeros((0, 3)),
    }


def manifest(d: Path) -> dict:
    return json.loads((d / "manifest.json").read_text())


def rewrite(d: Path, name: str, data: bytes) -> None:
    """Replace a file and regenerate the manifest entry, as a careful attacker would."""
    (d / name).write_bytes(data)
    m = manifest(d)
    m["files"][name] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    (d / "manifest.json").write_text(json.dumps(m))


def hidden(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


# -- validation helpers ------------------------------------------------------------------------


def test_check_field_types_ranges_and_choices():
    meta = {"n": 3, "t": 2, "flag": True, "name": "x", "nan": float("nan"), "none": None}
    assert check_field(meta, "n", int, low=1, high=3) == 3
    assert check_field(meta, "t", float) == 2.0 and isinstance(check_field(meta, "t", float), float)
    assert check_field(meta, "t", (int, float)) == 2 and isinstance(meta["t"], int)
    assert check_field(meta, "flag", bool) is True
    assert check_field(meta, "name", str, choices=["x", "y"]) == "x"
    assert check_field(meta, "none", int, optional=True, default=7) == 7
    assert check_field(meta, "absent", int, optional=True) is None
    assert check_field(meta, "none", (int, type(None))) is None
    for key, kind, kw, message in [
        ("flag", int, {}, "must be int, got bool"),
        ("n", int, {"high": 2}, "must be <= 2"),
        ("n", int, {"low": 4}, "must be >= 4"),
        ("name", str, {"choices": ["y"]}, "must be one of"),
        ("nan", float, {}, "must be finite"),
        ("none", int, {}, "must be int, got NoneType"),
        ("absent", int, {}, "missing"),
        ("name", (int, float), {}, "must be int or float"),
    ]:
        with pytest.raises(ModelFormatError, match=message) as info:
            check_field(meta, key, kind, **kw)
        assert repr(key) in str(info.value)


def test_check_keys_and_type():
    check_keys({"type": "A", "version": 1, "a": 1}, ["a"], ["b"])
    with pytest.raises(ModelFormatError, match="'c': unknown field"):
        check_keys({"a": 1, "c": 2}, ["a"])
    with pytest.raises(ModelFormatError, match="'a': missing"):
        check_keys({}, ["a"])
    assert check_type({"type": "A", "version": 2}, "A", (1, 2)) == 2
    with pytest.raises(ModelFormatError, match="expected 'A', got 'B'"):
        check_type({"type": "B", "version": 1}, "A")
    with pytest.raises(ModelFormatError, match="version 3 is not supported"):
        check_type({"type": "A", "version": 3}, "A")
    with pytest.raises(ModelFormatError, match="'version': must be int"):
        check_type({"type": "A", "version": "1"}, "A")
    with pytest.raises(ModelFormatError, match="not a dict"):
        check_type([1], "A")


def test_check_array():
    a = {"x": np.ones((2, 3)), "i": np.arange(4), "o": np.array([None]), "n": np.array([np.nan]),
         "big": np.array([1.0, 5.0]).astype(">f8"), "l": [1, 2],
         "rec": np.zeros(2, dtype=[("a", "f8")])}  # fmt: skip
    assert check_array(a, "x", dtype="f", ndim=2, shape=(None, 3), finite=True).shape == (2, 3)
    assert check_array(a, "i", dtype="iu", low=0, high=3).dtype.kind == "i"
    native = check_array(a, "big", dtype=np.float64)
    assert native.dtype == np.dtype("=f8") and native.tolist() == [1.0, 5.0]
    for key, kw, message in [
        ("x", {"shape": (2, 4)}, r"shape \(2, 3\), expected \(2, 4\)"),
        ("x", {"ndim": 1}, "must be 1-D"),
        ("x", {"dtype": "iu"}, "wrong dtype float64"),
        ("i", {"dtype": np.uint64}, "expected uint64"),
        ("i", {"high": 2}, "above 2"),
        ("n", {"finite": True}, "non-finite"),
        ("n", {"low": 0}, "below 0"),  # nan violates a bound
        ("o", {}, "unsupported dtype object"),
        ("rec", {}, "unsupported dtype"),
        ("l", {}, "must be a numpy array"),
        ("zz", {}, "missing"),
    ]:
        with pytest.raises(ModelFormatError, match=message) as info:
            check_array(a, key, **kw)
        assert f"array {key!r}" in str(info.value)


def test_nest_unnest_and_error_paths():
    child_meta = {"type": "Memory", "version": 1, "dim": 0}
    m, a = nest("hdc", child_meta, {"w": np.zeros(2)})
    assert m == {"hdc": child_meta} and list(a) == ["hdc/w"]
    outer_m, outer_a = nest("recognizer", {"type": "R", "version": 1, **m}, a)
    assert list(outer_a) == ["recognizer/hdc/w"]
    rm, ra = unnest("recognizer", outer_m, outer_a)
    cm, ca = unnest("hdc", rm, ra)
    assert cm == child_meta and list(ca) == ["w"]
    # Errors inside a child name the full path.
    with pytest.raises(ModelFormatError, match="'recognizer/hdc/dim': must be >= 1"):
        check_field(cm, "dim", int, low=1)
    with pytest.raises(ModelFormatError, match="'recognizer/hdc/w': shape"):
        check_array(ca, "w", shape=(3,))
    with pytest.raises(ModelFormatError, match="'recognizer/other': missing"):
        unnest("other", rm, ra)
    with pytest.raises(ValueError, match="prefix"):
        nest("a/b", {}, {})
    assert json.loads(json.dumps(cm)) == child_meta  # still a plain dict for JSON


# -- round trip ----------------------------------------------------------------------------------


def test_round_trip(tmp_path):
    d = tmp_path / "models" / "toy"  # missing parents are created
    a = arrays(3)
    a["fortran"] = np.asfortranarray(np.arange(6.0).reshape(2, 3))
    a["complex"] = np.array([1 + 2j])
    assert save_state(d, META, a, kind="Toy", provenance={"seed": 1, "trials": ["p1/x/0"]}) == d
    meta, back = load_state(d, kind="Toy")
    assert meta == META and set(back) == set(a)
    for k in a:
        assert back[k].dtype == a[k].dtype and np.array_equal(back[k], a[k]), k
    assert read_provenance(d) == {"seed": 1, "trials": ["p1/x/0"]}
    assert read_kind(d) == "Toy"
    assert sorted(p.name for p in d.iterdir()) == [
        "arrays.npz", "manifest.json", "meta.json", "provenance.json"]  # fmt: skip
    assert hidden(d.parent) == []  # no temporary, no lock file left
    m = manifest(d)
    assert m["format"] == state.FORMAT and m["version"] == state.VERSION and m["kind"] == "Toy"
    with zipfile.ZipFile(d / "arrays.npz") as z:
        assert all(i.compress_type == zipfile.ZIP_STORED for i in z.infolist())
    # Errors from a loaded state name the folder.
    with pytest.raises(ModelFormatError, match=f"{d}: state field 'dim'"):
        check_field(meta, "dim", int, high=10)
    save_state(tmp_path / "plain", {"type": "Toy", "version": 1}, {}, kind="Toy")
    assert read_provenance(tmp_path / "plain") == {}
    assert load_state(tmp_path / "plain", kind="Toy")[1] == {}


def test_save_rejects_unsaveable_input(tmp_path):
    d = tmp_path / "m"
    for meta, arr, kind, message in [
        ({"x": float("nan")}, {}, "Toy", "not JSON-able"),
        ({"x": object()}, {}, "Toy", "not JSON-able"),
        ([1], {}, "Toy", "meta must be a dict"),
        ({}, {"o": np.array([None])}, "Toy", "dtype object"),
        ({}, {"l": [1.0]}, "Toy", "must be a numpy array"),
        ({}, {"../x": np.zeros(1)}, "Toy", "array key"),
        ({}, {}, "bad kind!", "kind"),
    ]:
        with pytest.raises(ValueError, match=message):
            save_state(d, meta, arr, kind=kind)
    assert not d.exists()
    with pytest.raises(ValueError, match="nested"):
        save_state(d, {"x": json.loads("[" * 100 + "]" * 100)}, {}, kind="Toy")
    save_state(d, {"n": np.int64(3), "f": np.float32(0.5), "b": np.bool_(True)}, {}, kind="Toy")
    assert load_state(d, kind="Toy")[0] == {"n": 3, "f": 0.5, "b": True}


# -- refusing to clobber -------------------------------------------------------------------------


def test_force_and_refusal(tmp_path):
    d = tmp_path / "m"
    save_state(d, META, arrays(1), kind="Toy")
    with pytest.raises(OutputExistsError, match="holds a saved model; pass force"):
        save_state(d, META, arrays(2), kind="Toy")
    with pytest.raises(OutputExistsError):
        check_target(d)
    assert load_state(d, kind="Toy")[1]["w"][0, 0] == 1.0
    save_state(d, META, arrays(2), kind="Toy", force=True)
    assert load_state(d, kind="Toy")[1]["w"][0, 0] == 2.0
    assert isinstance(OutputExistsError("x"), FileExistsError | SharedControlError)

    user = tmp_path / "user"
    user.mkdir()
    (user / "controller.json").write_text("my notes")
    for force in (False, True):
        with pytest.raises(OutputExistsError, match="folder of other files"):
            save_state(user, META, arrays(), kind="Toy", force=force)
    assert (user / "controller.json").read_text() == "my notes"
    assert os.listdir(user) == ["controller.json"]

    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputExistsError, match="not a folder"):
        save_state(tmp_path / "file", META, arrays(), kind="Toy", force=True)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_target(empty) == empty
    save_state(empty, META, arrays(), kind="Toy")
    assert load_state(empty, kind="Toy")[0] == META
    assert check_target(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()


def test_old_layout_gives_a_clear_error_and_can_be_replaced(tmp_path):
    d = tmp_path / "old"
    d.mkdir()
    (d / "controller.json").write_text("{}")
    (d / "arrays.npz").write_bytes(b"")
    legacy = {"format": "shared_control.control.SharedController", "version": 1, "files": {}}
    (d / "manifest.json").write_text(json.dumps(legacy))
    with pytest.raises(ModelFormatError, match=r"shared-control 0\.1.*version 1.*fit the model"):
        load_state(d, kind="SharedController")
    with pytest.raises(OutputExistsError, match="pass force"):
        save_state(d, META, arrays(), kind="SharedController")
    save_state(d, META, arrays(), kind="SharedController", force=True)
    assert not (d / "controller.json").exists()


# -- tampering -----------------------------------------------------------------------------------


@pytest.fixture
def saved(tmp_path):
    d = tmp_path / "m"
    save_state(d, META, arrays(1), kind="Toy", provenance={"by": "test"})
    return d


def test_tampered_truncated_missing_extra(saved):
    d = saved
    meta = (d / "meta.json").read_bytes()
    (d / "meta.json").write_bytes(meta.replace(b'"dim": 64', b'"dim": 65'))
    with pytest.raises(ModelFormatError, match=r"meta\.json: sha256 mismatch"):
        load_state(d, kind="Toy")
    (d / "meta.json").write_bytes(meta)
    raw = (d / "arrays.npz").read_bytes()
    (d / "arrays.npz").write_bytes(raw[:-10])
    with pytest.raises(ModelFormatError, match=r"arrays\.npz: \d+ bytes, the manifest says"):
        load_state(d, kind="Toy")
    (d / "arrays.npz").write_bytes(raw)
    (d / "extra.json").write_text("{}")
    with pytest.raises(ModelFormatError, match=r"extra\.json: unexpected file"):
        load_state(d, kind="Toy")
    (d / "extra.json").unlink()
    (d / "provenance.json").unlink()
    with pytest.raises(ModelFormatError, match=r"provenance\.json: missing"):
        load_state(d, kind="Toy")
    with pytest.raises(ModelFormatError, match=r"provenance\.json: missing"):
        read_provenance(d)
    (d / "manifest.json").unlink()
    with pytest.raises(ModelFormatError, match=r"no manifest\.json"):
        load_state(d, kind="Toy")
    with pytest.raises(ModelFormatError, match="no such folder"):
        load_state(d.parent / "nope", kind="Toy")
    (d.parent / "f").write_text("x")
    with pytest.raises(ModelFormatError, match="not a folder"):
        load_state(d.parent / "f", kind="Toy")


def test_kind_version_and_manifest_fields(saved):
    d = saved
    with pytest.raises(ModelFormatError, match="holds a saved Toy, expected a SharedController"):
        load_state(d, kind="SharedController")
    good = manifest(d)
    for edit, message in [
        ({"version": 3}, "state format version 3 is not supported"),
        ({"version": True}, "version True is not supported"),
        ({"format": "other"}, "format is 'other'"),
        ({"extra": 1}, "unknown field"),
        ({"kind": 5}, "'kind' must be a string"),
        ({"files": {"meta.json": good["files"]["meta.json"]}}, "'files' must list"),
        ({"files": {**good["files"], "meta.json": {"sha256": "x", "bytes": 1}}}, "bad entry"),
    ]:
        (d / "manifest.json").write_text(json.dumps({**good, **edit}))
        with pytest.raises(ModelFormatError, match=message):
            load_state(d, kind="Toy")
    (d / "manifest.json").write_text("[" * 10_000)
    with pytest.raises(ModelFormatError, match="nested"):
        load_state(d, kind="Toy")
    (d / "manifest.json").write_bytes(b"\xff\xfe")
    with pytest.raises(ModelFormatError, match="not UTF-8"):
        load_state(d, kind="Toy")


def test_deep_nan_and_duplicate_json(saved):
    d = saved
    for data, message in [
        (b"[" * 100_000 + b"]" * 100_000, "nested 100000 deep"),
        (b'{"a": NaN}', "NaN is not allowed"),
        (b'{"a": 1, "a": 2}', "duplicate key"),
        (b"[1, 2]", "must be a JSON object"),
        (b'{"a": "\\ud800"' + b"}" * 0, "not valid JSON"),
    ]:
        rewrite(d, "meta.json", data)
        with pytest.raises(ModelFormatError, match=message) as info:
            load_state(d, kind="Toy")
        assert "meta.json" in str(info.value)


def _npy(shape_header: str, payload: bytes, descr: str = "<f8") -> bytes:
    header = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_header}, }}"
    header = header.ljust(117) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + payload


def _zip(members: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def test_bombs_and_malformed_arrays(saved):
    d = saved
    cases = [
        (_zip({"w.npy": _npy("(1000000, 1000000)", b"\0" * 64)}), "more than the cap"),
        (_zip({"w.npy": _npy("(100,)", b"\0" * 64)}), r"declares shape \(100,\) \(800 bytes\)"),
        (_zip({"w.npy": _npy("(8,)", b"\0" * 64)}, zipfile.ZIP_DEFLATED), "compressed members"),
        (_zip({"w.npy": _npy("(2,)", b"\0" * 16, descr="|O")}), "bad .npy header|not a plain"),
        (_zip({"w.txt": b"hello"}), "unexpected or duplicate member"),
        (_zip({"w.npy": b"not an npy file at all"}), "bad .npy header"),
        (_npy("(8,)", b"\0" * 64), "not a zip"),  # a bare .npy
        (b"garbage" * 10, "not a zip"),
    ]
    for data, message in cases:
        rewrite(d, "arrays.npz", data)
        t = time.perf_counter()
        with pytest.raises(ModelFormatError, match=message) as info:
            load_state(d, kind="Toy")
        assert time.perf_counter() - t < 1.0
        assert "arrays.npz" in str(info.value)
    rewrite(d, "arrays.npz", _zip({"w.npy": _npy("(8,)", b"\0" * 64)}))
    assert load_state(d, kind="Toy")[1]["w"].shape == (8,)


# -- symlinks ------------------------------------------------------------------------------------


def test_never_writes_through_symlinks(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    victim = outside / "precious.txt"
    victim.write_text("keep me")
    parent = tmp_path / "models"
    parent.mkdir()

    # The target folder itself is a link.
    (parent / "link").symlink_to(outside, target_is_directory=True)
    for force in (False, True):
        with pytest.raises(OutputExistsError, match="symbolic link"):
            save_state(parent / "link", META, arrays(), kind="Toy", force=force)

    # Links planted inside an existing model, where earlier versions wrote files.
    d = parent / "m"
    save_state(d, META, arrays(1), kind="Toy")
    for name in ("meta.json", "controller.json", "manifest.json.tmp"):
        target = outside / f"via-{name}"
        target.write_text("keep me")
        if (d / name).exists():
            (d / name).unlink()
        (d / name).symlink_to(target)
    save_state(d, META, arrays(2), kind="Toy", force=True)
    assert load_state(d, kind="Toy")[1]["w"][0, 0] == 2.0
    assert all(p.read_text() == "keep me" for p in outside.iterdir() if p.is_file())

    # A link named like a stale temporary, and a link as the lock file.
    fake = parent / ".m.1.deadbeef.tmp"
    fake.symlink_to(outside, target_is_directory=True)
    save_state(d, META, arrays(3), kind="Toy", force=True)
    assert not os.path.lexists(fake) and victim.read_text() == "keep me"
    (parent / ".m.lock").symlink_to(victim)
    with pytest.raises(OutputExistsError, match="lock"):
        save_state(d, META, arrays(4), kind="Toy", force=True)
    assert victim.read_text() == "keep me"
    (parent / ".m.lock").unlink()

    # Single files.
    (parent / "report.md").symlink_to(victim)
    with pytest.raises(OutputExistsError, match="symbolic link"):
        atomic_write_bytes(parent / "report.md", b"overwritten")
    assert victim.read_text() == "keep me"
    assert sorted(os.listdir(outside)) == sorted(["precious.txt", "via-meta.json",
                                                  "via-controller.json", "via-manifest.json.tmp"])


def test_load_refuses_links_inside(saved, tmp_path):
    copy = tmp_path / "meta-copy.json"
    copy.write_bytes((saved / "meta.json").read_bytes())
    (saved / "meta.json").unlink()
    (saved / "meta.json").symlink_to(copy)
    with pytest.raises(ModelFormatError, match=r"meta\.json: is a symbolic link, not a regular"):
        load_state(saved, kind="Toy")
    # Reading through a link to a whole state folder is fine (nothing is written).
    (saved / "meta.json").unlink()
    copy.rename(saved / "meta.json")
    (tmp_path / "current").symlink_to(saved, target_is_directory=True)
    assert load_state(tmp_path / "current", kind="Toy")[0] == META


# -- modes, single files, clean-up ---------------------------------------------------------------


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_modes_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        d = tmp_path / "m"
        save_state(d, META, arrays(), kind="Toy", provenance={"a": 1})
        atomic_write_bytes(tmp_path / "r.md", b"x")
    finally:
        os.umask(old)
    assert (d.stat().st_mode & 0o777) == 0o777 & ~mask
    for p in d.iterdir():
        assert (p.stat().st_mode & 0o777) == 0o666 & ~mask, p
    assert ((tmp_path / "r.md").stat().st_mode & 0o777) == 0o666 & ~mask


def test_atomic_writer(tmp_path):
    path = tmp_path / "f.bin"
    atomic_write_bytes(path, b"one")
    with pytest.raises(RuntimeError), atomic_writer(path) as fh:
        fh.write(b"half")
        raise RuntimeError("interrupted")
    assert path.read_bytes() == b"one" and hidden(tmp_path) == []
    with pytest.raises(OutputExistsError, match="exists"):
        atomic_write_bytes(path, b"two", overwrite=False)
    with pytest.raises(OutputExistsError, match="is a folder"):
        atomic_write_bytes(tmp_path, b"two")
    # Temporaries of dead processes go; a live process's recent one stays.
    dead = tmp_path / ".f.bin.999999999.0badf00d.tmp"
    live = tmp_path / f".f.bin.{os.getppid()}.0badf00d.tmp"
    old = tmp_path / f".f.bin.{os.getppid()}.01df00d0.tmp"
    for p in (dead, live, old):
        p.write_bytes(b"x" * 1000)
    os.utime(old, (time.time() - state.STALE_AGE_S - 10,) * 2)
    atomic_write_bytes(path, b"two")
    assert path.read_bytes() == b"two"
    assert hidden(tmp_path) == [live.name]


# -- crashes and races ---------------------------------------------------------------------------

CHILD = textwrap.dedent(
    """
    import sys
    import numpy as np
    from shared_control import state
    from shared_control.state import _container
    target, fallback = sys.argv[1], sys.argv[2] == "1"
    if fallback:  # no RENAME_EXCHANGE: rename aside, rename in, remove
        _container.rename_exchange = lambda a, b: False
    gen = 0
    while True:
        gen += 1
        meta = {"type": "Toy", "version": 1, "gen": gen, "pid": PID}
        arrays = {f"a{k}": np.full(20_000, gen, dtype=np.int64) for k in range(12)}
        state.save_state(target, meta, arrays, kind="Toy", force=True)
        if gen == 1:
            print("saved", flush=True)
        if len(sys.argv) > 3 and gen >= int(sys.argv[3]):
            break
    """
).replace("PID", "__import__('os').getpid()")


def _consistent(d: Path) -> int:
    meta, arrs = load_state(d, kind="Toy")
    assert set(arrs) == {f"a{k}" for k in range(12)}
    for a in arrs.values():
        assert (a == meta["gen"]).all()
    return meta["gen"]


def _child(target: Path, fallback: bool, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, str(target), "1" if fallback else "0", *extra],
        stdout=subprocess.PIPE, env=env,
    )  # fmt: skip


@pytest.mark.parametrize("fallback", [False, True], ids=["exchange", "rename-aside"])
def test_kill_9_during_saves_always_leaves_a_loadable_state(tmp_path, fallback):
    d = tmp_path / "m"
    zeros = {f"a{k}": np.zeros(20_000, dtype=np.int64) for k in range(12)}
    save_state(d, {"type": "Toy", "version": 1, "gen": 0}, zeros, kind="Toy")
    rng = random.Random(15)
    killed_mid = 0
    for _ in range(12):
        p = _child(d, fallback)
        assert p.stdout.readline() == b"saved\n"
        time.sleep(rng.uniform(0.0, 0.15))
        p.send_signal(signal.SIGKILL)
        p.wait()
        p.stdout.close()
        killed_mid += any(n.endswith((".tmp", ".old", ".lock")) for n in hidden(tmp_path))
        _consistent(d)  # old or new, complete; repairs a killed rename-aside
    save_state(d, {"type": "Toy", "version": 1, "gen": -1},
               {f"a{k}": np.full(20_000, -1, dtype=np.int64) for k in range(12)},
               kind="Toy", force=True)  # fmt: skip
    assert _consistent(d) == -1
    assert hidden(tmp_path) == []  # the killed runs' temporaries were cleaned
    assert killed_mid >= 3  # the kills really landed inside saves


def test_load_repairs_a_swap_killed_between_the_renames(saved):
    backup = saved.parent / ".m.999999999.0123abcd.old"
    saved.rename(backup)  # the state left aside, the new one never renamed in
    assert load_state(saved, kind="Toy")[0] == META
    assert saved.is_dir() and not backup.exists()


def test_concurrent_writers_and_readers(tmp_path):
    d = tmp_path / "m"
    writers = [_child(d, fallback, "15") for fallback in (False, True)]
    seen = set()
    deadline = time.time() + 30
    while any(w.poll() is None for w in writers) and time.time() < deadline:
        if d.exists():
            seen.add(_consistent(d))
        time.sleep(0.005)
    for w in writers:
        assert w.wait(timeout=30) == 0
        w.stdout.close()
    assert _consistent(d) == 15 and seen
    meta, _ = load_state(d, kind="Toy")
    assert meta["pid"] in {w.pid for w in writers}
    assert hidden(tmp_path) == []


def test_disk_full_leaves_the_old_state(saved, monkeypatch):
    real = _container._write_new

    def full(dfd, name, *args, **kwargs):
        if name == "arrays.npz":
            raise OSError(28, "No space left on device")
        return real(dfd, name, *args, **kwargs)

    monkeypatch.setattr(_container, "_write_new", full)
    with pytest.raises(OSError, match="No space left"):
        save_state(saved, META, arrays(9), kind="Toy", force=True)
    assert load_state(saved, kind="Toy")[1]["w"][0, 0] == 1.0
    assert hidden(saved.parent) == []


def test_a_full_disk_error_names_the_file(saved, tmp_path, monkeypatch, capsys):
    """fsync (or write) failing with ENOSPC carries no file name; the error must give one."""
    import errno as errno_mod

    from shared_control.cli import main

    real_fsync = os.fsync

    def full(fd):
        if os.path.isfile(f"/proc/self/fd/{fd}"):  # file data, not a folder
            raise OSError(errno_mod.ENOSPC, "No space left on device")
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match="No space left") as exc:
        save_state(saved, META, arrays(9), kind="Toy", force=True)
    assert exc.value.filename == str(saved) and exc.value.errno == errno_mod.ENOSPC
    with pytest.raises(OSError) as exc:
        atomic_write_bytes(tmp_path / "report.md", b"x")
    assert exc.value.filename == str(tmp_path / "report.md")
    # the command line: one line naming the output file, exit 2
    out = tmp_path / "twin.h5"
    assert main(["generate", "--out", str(out), "--n-subjects", "1", "--n-trials", "1",
                 "--adls", "drink_from_cup"]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "no space left on device" in line and f"{out}:" in line, line
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert load_state(saved, kind="Toy")[1]["w"][0, 0] == 1.0


# -- fuzz: damaged files end in ModelFormatError, never in another exception ---------------------

FUZZ = settings(max_examples=80, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz") / "m"
    save_state(d, META, arrays(1), kind="Toy", provenance={"by": "fuzz"})
    return {p.name: p.read_bytes() for p in d.iterdir()}


@FUZZ
@given(
    name=st.sampled_from(["manifest.json", "meta.json", "arrays.npz", "provenance.json"]),
    edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)),
                   max_size=6),
    cut=st.none() | st.floats(0, 1),
    reseal=st.booleans(),
)
def test_fuzz_damaged_state(pristine, tmp_path, name, edits, cut, reseal):
    d = tmp_path / "m"
    d.mkdir(exist_ok=True)
    for n, data in pristine.items():
        (d / n).write_bytes(data)
    b = bytearray(pristine[name])
    for where, byte in edits:
        b[min(int(where * len(b)), len(b) - 1)] = byte
    if cut is not None:
        b = b[: int(cut * len(b))]
    if reseal and name != "manifest.json":
        rewrite(d, name, bytes(b))  # checksum regenerated: the parsers themselves are exercised
    else:
        (d / name).write_bytes(bytes(b))
    try:
        meta, arrs = load_state(d, kind="Toy")
        read_provenance(d)
    except ModelFormatError as exc:
        assert str(d) in str(exc)
        return
    if bytes(b) != pristine[name] and not reseal:
        assert name == "manifest.json"  # e.g. whitespace or key order inside the manifest
    assert isinstance(meta, dict) and all(isinstance(a, np.ndarray) for a in arrs.values())
