"""The export folder, its presets and the ``shared-control export`` command."""

from __future__ import annotations

import json

import pytest

from shared_control.cli import main
from shared_control.device import PRESETS, export_controller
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
    from pathlib import Path

    from shared_control.device import DEVICE_BUDGET, DEVICE_CHANNEL_STEP, DEVICE_PARAMS

    results = Path(__file__).resolve().parents[2] / "benchmarks" / "results"
    chosen = json.loads((results / "device_preset.json").read_text())
    assert chosen["preset"] == DEVICE_PARAMS | {"channel_step": DEVICE_CHANNEL_STEP}
    assert chosen["budget"] == DEVICE_BUDGET
    row = next(r for r in chosen["rows"] if (r["dim"], r["n_kernels"], r["channel_step"]) ==
               (DEVICE_PARAMS["dim"], DEVICE_PARAMS["n_kernels"], DEVICE_CHANNEL_STEP))
    assert row["fits"]
    full = next(r for r in chosen["rows"] if r["dim"] == 10_000)
    assert row["accuracy"] >= full["accuracy"] - 0.02
