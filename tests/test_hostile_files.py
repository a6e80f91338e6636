"""Hostile files: FIFOs, folders and devices under a file's name, HDF5 links out of the file.

Every reader of a user's file must refuse anything but a regular file without blocking (opening
a FIFO for reading waits for a writer forever), and HDF5 readers must refuse external links,
soft links, virtual datasets and external storage. Each case runs in a forked child with a
deadline, so a reader that blocks fails its test instead of hanging the suite.
"""

from __future__ import annotations

import io
import json
import os
import select
import signal
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from shared_control.data import Dataset, Profile, Trial, default_profile, load_sequences
from shared_control.errors import DataFormatError, ModelFormatError, ProfileError
from shared_control.state import check_target, load_state, read_kind, read_provenance, save_state

DEADLINE_S = 20.0  # generous: a loaded 2-core machine; a blocked reader never returns


def in_child(fn, deadline_s: float = DEADLINE_S):
    """Run ``fn()`` in a forked child; return ``("ok", value)`` or ``("raise", type, message)``.

    Fails the test when the child has not answered by the deadline (the reader blocked).
    """
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: answer through the pipe, never return into pytest
        try:
            os.close(r)
            try:
                out = ["ok", fn()]
            except BaseException as exc:  # reported to the parent
                out = ["raise", type(exc).__name__, str(exc)]
            os.write(w, json.dumps(out, default=repr).encode())
        finally:
            os._exit(0)
    os.close(w)
    try:
        ready, _, _ = select.select([r], [], [], deadline_s)
        if not ready:
            os.kill(pid, signal.SIGKILL)
            pytest.fail(f"blocked for more than {deadline_s} s (a FIFO or link followed?)")
        chunks = []
        while chunk := os.read(r, 1 << 16):
            chunks.append(chunk)
    finally:
        os.close(r)
        os.waitpid(pid, 0)
    return tuple(json.loads(b"".join(chunks)))


def refused(fn, kind: str, *parts: str) -> str:
    """Assert that ``fn()`` raises ``kind`` in time with every one of ``parts`` in the message."""
    out = in_child(fn)
    assert out[0] == "raise", f"accepted: {out}"
    assert out[1] == kind, out
    for part in parts:
        assert part in out[2], out
    return out[2]


def cli(argv: list[str]) -> tuple[int, str]:
    """Run the command line in a child; return its exit code and standard error."""
    from shared_control.cli import main

    def run() -> list:
        err = io.StringIO()
        sys.stderr, sys.stdout = err, io.StringIO()
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        return [code, err.getvalue()]

    out = in_child(run)
    assert out[0] == "ok", out
    code, err = out[1]
    assert "Traceback" not in err
    return code, err


# -- fixtures ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def profile() -> Profile:
    return default_profile()


def small_trial(profile: Profile, trial: int = 0, seed: int = 0) -> Trial:
    rng = np.random.default_rng(seed)
    segs = profile.habitual_segments("open_jar", None)
    labels = [name for name, _ in segs for _ in range(3)]
    index = [k for k, _ in enumerate(segs) for _ in range(3)]
    last = [rep for _, rep in segs for _ in range(3)]
    n = len(labels)
    return Trial("s1", "open_jar", trial, 0.1 * rng.random((n, 4)),
                 rng.normal(size=(n, 3)), labels, index, ["no_contact"] * n, last)


@pytest.fixture
def dataset_file(profile, tmp_path) -> Path:
    path = tmp_path / "data.h5"
    Dataset([small_trial(profile, 0, 0), small_trial(profile, 1, 1)], profile=profile).save(path)
    return path


@pytest.fixture
def model_dir(tmp_path) -> Path:
    out = tmp_path / "m"
    save_state(out, {"type": "Toy", "version": 1}, {"w": np.arange(3.0)}, kind="Toy",
               provenance={"command": "test"})
    return out


def fifo(path: Path) -> Path:
    if path.exists():
        path.unlink()
    os.mkfifo(path)
    return path


def replace_emg(path: Path, make) -> None:
    """Replace ``/trials/00000/emg`` of a dataset file by ``make(group, emg_values)``."""
    with h5py.File(path, "r+") as f:
        g = f["trials/00000"]
        emg = g["emg"][()]
        del g["emg"]
        make(g, emg)


# -- the model folder -------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["manifest.json", "meta.json", "arrays.npz", "provenance.json"])
def test_a_fifo_in_a_model_folder_is_refused_in_time(model_dir, name):
    fifo(model_dir / name)
    for reader in (lambda: load_state(model_dir, kind="Toy"), lambda: read_kind(model_dir),
                   lambda: read_provenance(model_dir)):  # fmt: skip
        out = in_child(reader)
        if name == "arrays.npz" and out[0] == "ok":
            continue  # read_kind and read_provenance do not open the arrays
        assert out[:2] == ("raise", "ModelFormatError"), out
        assert f"{name}: is a FIFO (named pipe), not a regular file" in out[2], out
    # fit --out's output check: a folder holding a FIFO is not a saved model (never replaced)
    if name == "manifest.json":
        refused(lambda: check_target(model_dir, force=True), "OutputExistsError",
                "folder of other files")


def test_arrays_npz_as_a_folder_names_the_file(model_dir):
    (model_dir / "arrays.npz").unlink()
    (model_dir / "arrays.npz").mkdir()
    message = refused(lambda: load_state(model_dir, kind="Toy"), "ModelFormatError",
                      "arrays.npz: is a folder, not a regular file")
    assert str(model_dir) in message


def test_a_device_in_a_model_folder_is_never_opened(model_dir, monkeypatch):
    (model_dir / "meta.json").unlink()
    (model_dir / "meta.json").symlink_to("/dev/zero")  # a link, and a device behind it
    with pytest.raises(ModelFormatError, match=r"meta\.json: is a symbolic link"):
        load_state(model_dir, kind="Toy")
    from shared_control.state import open_regular

    opened = []
    real_open = os.open
    monkeypatch.setattr(os, "open", lambda *a, **k: opened.append(a[0]) or real_open(*a, **k))
    with pytest.raises(DataFormatError, match="/dev/zero: is a character device"):
        open_regular("/dev/zero", error=DataFormatError)
    assert opened == []  # refused from stat, before any open


# -- dataset files ----------------------------------------------------------------------------


def test_a_fifo_as_a_dataset_file_is_refused_in_time(tmp_path):
    path = fifo(tmp_path / "data.h5")
    refused(lambda: Dataset.load(path), "DataFormatError",
            f"{path}: is a FIFO (named pipe), not a regular file")


def test_an_external_link_to_a_fifo_is_refused_in_time(dataset_file, tmp_path):
    pipe = fifo(tmp_path / "pipe.h5")
    replace_emg(dataset_file, lambda g, emg: g.__setitem__("emg", h5py.ExternalLink(pipe, "/emg")))
    refused(lambda: Dataset.load(dataset_file), "DataFormatError", str(dataset_file),
            "/trials/00000/emg: is an HDF5 external link", "pipe.h5")


def test_an_external_link_to_a_regular_file_is_refused(dataset_file, tmp_path):
    other = tmp_path / "other.h5"

    def link(g, emg):
        with h5py.File(other, "w") as o:
            o["emg"] = emg  # the same values: today the checksum passes and it loads
        g["emg"] = h5py.ExternalLink(other, "/emg")

    replace_emg(dataset_file, link)
    refused(lambda: Dataset.load(dataset_file), "DataFormatError",
            "/trials/00000/emg: is an HDF5 external link to '/emg' in file", "other.h5")


def test_a_soft_link_out_of_the_trial_is_refused(dataset_file):
    replace_emg(dataset_file,
                lambda g, emg: g.__setitem__("emg", h5py.SoftLink("/trials/00001/emg")))
    refused(lambda: Dataset.load(dataset_file), "DataFormatError",
            "/trials/00000/emg: is an HDF5 soft link to '/trials/00001/emg'")
    with h5py.File(dataset_file, "r+") as f:  # a whole trial as a soft link to another one
        del f["trials/00000"]
        f["trials/00000"] = h5py.SoftLink("/trials/00001")
    refused(lambda: Dataset.load(dataset_file), "DataFormatError",
            "/trials/00000: is an HDF5 soft link")


def test_a_virtual_dataset_is_refused(dataset_file, tmp_path):
    other = tmp_path / "source.h5"

    def virtual(g, emg):
        with h5py.File(other, "w") as o:
            o["emg"] = emg
        layout = h5py.VirtualLayout(shape=emg.shape, dtype=emg.dtype)
        layout[:] = h5py.VirtualSource(str(other), "emg", shape=emg.shape)
        g.create_virtual_dataset("emg", layout)

    replace_emg(dataset_file, virtual)
    refused(lambda: Dataset.load(dataset_file), "DataFormatError",
            "/trials/00000/emg: is a virtual dataset")


def test_external_storage_in_a_fifo_is_refused_in_time(dataset_file, tmp_path):
    raw = tmp_path / "raw.bin"

    def external(g, emg):
        g.create_dataset("emg", data=emg, external=[(str(raw), 0, h5py.h5f.UNLIMITED)])

    replace_emg(dataset_file, external)
    fifo(raw)
    refused(lambda: Dataset.load(dataset_file), "DataFormatError",
            "/trials/00000/emg: stores its values in external file(s)", "raw.bin")


def test_a_live_recording_with_a_link_out_is_refused(tmp_path):
    from shared_control.live import load_recording

    pipe = fifo(tmp_path / "pipe.h5")
    path = tmp_path / "s.live.h5"
    with h5py.File(path, "w") as f:
        f.create_group("frames")["emg"] = h5py.ExternalLink(pipe, "/x")
    refused(lambda: load_recording(path), "DataFormatError", "/frames/emg: is an HDF5 external")
    fifo(path)
    refused(lambda: load_recording(path), "DataFormatError", "is a FIFO (named pipe)")


# -- profiles and other text files ------------------------------------------------------------


def test_a_fifo_as_a_profile_postures_corpus_or_calibration_is_refused_in_time(tmp_path):
    from shared_control.data import load_postures
    from shared_control.live import ForceStateEstimator

    pipe = fifo(tmp_path / "p.toml")
    message = refused(lambda: Profile.load(pipe), "ProfileError", "is a FIFO (named pipe)")
    assert message.startswith(f"{pipe}: is a FIFO")
    refused(lambda: load_postures(pipe), "ProfileError", f"{pipe}: is a FIFO")
    refused(lambda: load_sequences(pipe), "DataFormatError", f"{pipe}: is a FIFO")
    refused(lambda: ForceStateEstimator.load(pipe), "DataFormatError", "is a FIFO")
    # a folder gives the same kind of message naming the file
    (tmp_path / "p.d").mkdir()
    with pytest.raises(ProfileError, match=r"p\.d: is a folder, not a regular file"):
        Profile.load(tmp_path / "p.d")


# -- the command line -------------------------------------------------------------------------


def test_cli_info_and_run_refuse_hostile_inputs_in_time(model_dir, dataset_file, tmp_path,
                                                         monkeypatch):  # fmt: skip
    fifo(model_dir / "manifest.json")
    code, err = cli(["info", str(model_dir)])
    assert code == 2 and "manifest.json: is a FIFO (named pipe)" in err, err
    code, err = cli(["run", "--model", str(model_dir), "--replay", str(dataset_file)])
    assert code == 2 and "manifest.json: is a FIFO (named pipe)" in err, err
    code, err = cli(["fit", "--data", str(dataset_file), "--out", str(model_dir)])
    assert code == 2 and "not a saved shared-control state" in err, err

    pipe = fifo(tmp_path / "pipe.h5")
    code, err = cli(["info", str(pipe)])
    assert code == 2 and "pipe.h5: is a FIFO (named pipe)" in err, err
    code, err = cli(["run", "--model", str(model_dir), "--replay", str(pipe)])
    assert code == 2 and "pipe.h5: is a FIFO (named pipe), not a regular file" in err, err

    replace_emg(dataset_file, lambda g, emg: g.__setitem__("emg", h5py.ExternalLink(pipe, "/e")))
    code, err = cli(["info", str(dataset_file)])
    assert code == 2 and "/trials/00000/emg: is an HDF5 external link" in err, err
    # run loads the model first: a stand-in model, so that the replay file is what is read
    from shared_control.control import SharedController

    monkeypatch.setattr(SharedController, "load", classmethod(lambda cls, path: object()))
    code, err = cli(["run", "--model", str(tmp_path), "--replay", str(dataset_file)])
    assert code == 2 and "/trials/00000/emg: is an HDF5 external link" in err, err


def test_in_child_fails_a_reader_that_blocks():
    with pytest.raises(pytest.fail.Exception, match="blocked"):
        in_child(lambda: time.sleep(60), deadline_s=0.5)
