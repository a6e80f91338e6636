"""The export folder, its presets and the ``shared-control export`` command."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from shared_control.cli import main
from shared_control.control import SharedController
from shared_control.device import (
    DEVICE_BUDGET,
    DEVICE_CHANNEL_STEP,
    DEVICE_PARAMS,
    PRESETS,
    export_controller,
)
from shared_control.errors import OutputExistsError


def test_export_writes_the_library(tiny_export):
    out, report = tiny_export
    assert sorted(p.name for p in out.iterdir()) == ["sc.c", "sc.h", "sc_export.json",
                                                      "sc_model.c", "sc_model.h"]
    manifest = json.loads((out / "sc_export.json").read_text())
    assert manifest["report"]["state_bytes"] == report.state_bytes
    assert manifest["word_bits"] == 32
    src = (out / "sc.c").read_text() + (out / "sc_model.c").read_text()
    includes = {ln.split()[1] for ln in src.splitlines() if ln.startswith("#include")}
    assert includes == {"<math.h>", "<string.h>", '"sc.h"'}
    assert "malloc" not in src and "free(" not in src
    assert report.table_bytes > 0 and report.dim == 1024


def test_export_refuses_to_overwrite(tiny_controller, tiny_export, tmp_path):
    out, _ = tiny_export
    with pytest.raises(OutputExistsError, match="--force"):
        export_controller(tiny_controller, out)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="other files"):
        export_controller(tiny_controller, other, force=True)
    assert (other / "notes.txt").read_text() == "mine"


def test_presets(tiny_controller, tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="preset must be one of"):
        export_controller(tiny_controller, tmp_path / "x", preset="tiny")
    report = export_controller(tiny_controller, tmp_path / "dev", preset="device")
    assert report.preset == "device"
    monkeypatch.setitem(PRESETS, "device", {"flash_bytes": 1024, "ram_bytes": 1024})
    with pytest.raises(ValueError, match="budget"):
        export_controller(tiny_controller, tmp_path / "dev2", preset="device")
    assert not (tmp_path / "dev2").exists()


def test_cli_export(tiny_controller, tmp_path, capsys):
    model = tmp_path / "model"
    tiny_controller.save(model)
    out = tmp_path / "c"
    assert main(["export", "--model", str(model), "--out", str(out)]) == 0
    assert "sizeof(sc_state)" in capsys.readouterr().out
    assert (out / "sc_model.c").is_file()
    assert main(["export", "--model", str(model), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse: bad usage
        main(["export", "--model", str(tmp_path / "none"), "--out", str(out)])
    assert exc.value.code == 2
    assert main(["export", "--model", str(model), "--out", str(out), "--force",
                 "--preset", "device"]) == 0


def test_device_params_are_the_measured_preset():
    results = Path(__file__).resolve().parents[2] / "benchmarks" / "results"
    chosen = json.loads((results / "device_preset.json").read_text())
    fit = {k: DEVICE_PARAMS[k] for k in ("dim", "n_kernels", "acc_features")}
    assert chosen["preset"] == fit | {"channel_step": DEVICE_CHANNEL_STEP}
    assert chosen["budget"] == DEVICE_BUDGET
    refill = json.loads((results / "device_refill.json").read_text())
    assert refill["refill_frames"] == DEVICE_PARAMS["refill_frames"]
    assert {k: refill["preset"][k] for k in chosen["preset"]} == chosen["preset"]
    row = next(r for r in chosen["rows"] if (r["dim"], r["n_kernels"], r["channel_step"],
                                             r["acc_features"]) ==
               (*(fit[k] for k in ("dim", "n_kernels")), DEVICE_CHANNEL_STEP,
                fit["acc_features"]))
    assert row["fits"]
    full = next(r for r in chosen["rows"] if r["dim"] == 10_000)
    assert row["accuracy"] >= full["accuracy"] - 0.02


def test_fit_device_reads_the_preset_electrodes_end_to_end(tiny_twin, tmp_path, capsys):
    """``fit --device`` fits DEVICE_PARAMS on every DEVICE_CHANNEL_STEP-th electrode and
    saves them; ``run`` and ``adapt`` then read those columns of a full recording, ``info``
    names them, and the model exports under the device budget."""
    data = tmp_path / "twin.h5"
    tiny_twin.save(data)
    model = tmp_path / "m"
    assert main(["fit", "--data", str(data), "--trials", "0,1", "--device",
                 "--out", str(model)]) == 0
    n = tiny_twin.trials[0].emg.shape[1]
    ctl = SharedController.load(model)
    assert tuple(ctl.electrodes) == tuple(range(0, n, DEVICE_CHANNEL_STEP))
    assert ctl.n_emg_channels_ == len(range(0, n, DEVICE_CHANNEL_STEP))
    for k, v in DEVICE_PARAMS.items():
        assert getattr(ctl, k) == v or list(getattr(ctl, k)) == list(v), k
    capsys.readouterr()
    assert main(["info", str(model)]) == 0
    assert f"electrodes read: 0, {DEVICE_CHANNEL_STEP}," in capsys.readouterr().out
    assert main(["run", "--model", str(model), "--replay", str(data), "--trial", "2"]) == 0
    assert main(["adapt", "--model", str(model), "--data", str(data),
                 "--out", str(tmp_path / "m2")]) == 0
    assert main(["export", "--model", str(model), "--out", str(tmp_path / "c"),
                 "--preset", "device"]) == 0
    manifest = json.loads((tmp_path / "c" / "sc_export.json").read_text())
    assert manifest["electrodes"] == list(range(0, n, DEVICE_CHANNEL_STEP))
    # a recording that lacks a preset electrode is refused, naming the file and the model
    few = tmp_path / "few.h5"
    tiny_twin.select_channels(range(5)).save(few)
    capsys.readouterr()
    assert main(["run", "--model", str(model), "--replay", str(few)]) == 2
    err = capsys.readouterr().err
    assert str(few) in err and str(model) in err and "does not exist" in err
    assert main(["fit", "--data", str(data), "--device", "--dim", "2048",
                 "--out", str(tmp_path / "m3")]) == 2
    assert "--device" in capsys.readouterr().err
