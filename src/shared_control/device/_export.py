"""``export_controller``: write the C library of a fitted controller into a folder."""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from shared_control.device._emit import model_header, model_source, state_bytes
from shared_control.device._tables import Tables, collect
from shared_control.errors import OutputExistsError

__all__ = ["DEVICE_BUDGET", "DEVICE_CHANNEL_STEP", "DEVICE_PARAMS", "PRESETS", "ExportReport",
           "export_controller", "table_bytes", "table_parts"]

#: The files every export holds besides its manifest.
SOURCES = ("sc.h", "sc.c", "sc_model.h", "sc_model.c")
#: The manifest an export writes (and the only thing that lets ``force`` replace a folder).
MANIFEST = "sc_export.json"
#: An STM32F4-class part: 1 MB of flash for the tables, 192 KB of RAM for the state.
DEVICE_BUDGET = {"flash_bytes": 1 << 20, "ram_bytes": 192 << 10}
#: The fit of the ``device`` preset, chosen by ``benchmarks/device_preset.py``
#: (``benchmarks/results/device_preset.json``): within 2 points of the full model on the twin
#: and on flexemg and within :data:`DEVICE_BUDGET`, the fewest accelerometer channels of its
#: classifiers, the least encoding work (electrodes x dimension), then the fewest kernels;
#: ``refill_frames`` by ``benchmarks/device_refill.py``. ``SharedController(profile,
#: **DEVICE_PARAMS, electrodes=range(0, n_channels, DEVICE_CHANNEL_STEP))``, or
#: ``shared-control fit --device``.
DEVICE_PARAMS = {"dim": 8192, "n_kernels": 420, "acc_features": "raw", "refill_frames": 9}
#: The ``device`` preset reads every 3rd electrode from the first (20 of the twin's 59).
DEVICE_CHANNEL_STEP = 3
#: The export presets: what each checks the model against (None: no limit).
PRESETS = {"full": None, "device": DEVICE_BUDGET}


@dataclass
class ExportReport:
    """What an export wrote.

    Attributes
    ----------
    out : str
        The folder.
    preset : str
    table_bytes : int
        Bytes of the constant tables (flash on a device, before the code).
    state_bytes : int
        ``sizeof(sc_state)``, the RAM the stream state needs.
    dim, n_adls, n_rocket_models, n_features : int
        Hypervector dimension, ADLs, MiniRocket classifiers and their features in all.
    parts : dict of str to int
        ``table_bytes`` by part of the model (:func:`table_parts`).
    """

    out: str
    preset: str
    table_bytes: int
    state_bytes: int
    dim: int
    n_adls: int
    n_rocket_models: int
    n_features: int
    parts: dict

    def summary(self) -> str:
        """One line for the command line."""
        return (f"wrote {self.out}: tables {self.table_bytes / 1024:.1f} KB, state "
                f"(sizeof(sc_state) = SC_STATE_BYTES) {self.state_bytes} bytes "
                f"({self.state_bytes / 1024:.1f} KB); D = {self.dim}, {self.n_adls} ADLs, "
                f"{self.n_rocket_models} MiniRocket classifiers, {self.n_features} features")


#: Which part of the model each table belongs to (the memory map of docs/device.md).
_PARTS = {"channel_low": "encoder", "inv_span": "encoder", "channel_vectors": "encoder",
          "level_vectors": "encoder", "anchor": "encoder", "spatial_pattern": "encoder",
          "spatial_tie": "encoder",
          "window_tie": "encoder", "protos": "adl_prototypes", "proto_adl": "adl_prototypes",
          "proto_present": "adl_prototypes", "ind_start": "indicators",
          "ind_protos": "indicators", "ind_sub": "indicators", "ind_last": "indicators",
          "ind_present": "indicators"}
#: ... and the parts of the tables named by a prefix.
_PREFIXES = {"r_": "recall", "t_": "trackers", "e_": "emg_subtask", "p_": "policy"}


def table_parts(t: Tables) -> dict[str, int]:
    """Bytes of the constant tables of ``t`` by part: ``encoder`` (value ranges, channel,
    level, anchor and tie vectors), ``adl_prototypes``, ``indicators``, ``recall`` (program,
    key, force and actuation vectors, routes) and one ``minirocket/<name>`` per classifier
    (dilations, channel combinations, biases, fixed-point weights)."""
    parts: dict[str, int] = {}
    for k, a in t.arrays.items():
        part = _PARTS.get(k) or _PREFIXES.get(k[:2], "other")
        parts[part] = parts.get(part, 0) + int(a.nbytes)
    for r in t.rockets:
        parts[f"minirocket/{r.name}"] = 96 + sum(int(np.asarray(a).nbytes) for a in (
            r.dilations, r.n_features_per_dilation, r.n_channels_per_combination,
            r.channel_indices, r.biases, r.weight, r.offset, r.cols))
    return parts


def table_bytes(t: Tables) -> int:
    """Bytes of every constant table of ``t`` (arrays and MiniRocket models)."""
    return sum(table_parts(t).values())


def _check_out(out: Path, force: bool) -> None:
    if out.is_symlink():
        raise OutputExistsError(f"{out}: is a symbolic link; give a real folder")
    if out.exists():
        if not out.is_dir():
            raise OutputExistsError(f"{out}: exists and is not a folder")
        entries = list(out.iterdir())
        if entries and not (out / MANIFEST).is_file():
            raise OutputExistsError(f"{out}: a folder of other files; give a new or empty "
                                    "folder")
        if entries and not force:
            raise OutputExistsError(f"{out}: holds an export; pass force=True (--force) to "
                                    "replace it")


def export_controller(controller, out, *, preset: str = "full",
                      force: bool = False) -> ExportReport:
    """Write the C99 library of a fitted controller into the folder ``out``.

    The folder gets ``sc.h`` and ``sc.c`` (the kernels, the same for every model),
    ``sc_model.h`` and ``sc_model.c`` (this model's sizes and constant tables) and
    ``sc_export.json`` (the sizes and names, for tools).

    Parameters
    ----------
    controller : SharedController
        A fitted controller (``SharedController.load(dir)`` or ``fit``).
    out : str or Path
        The folder to write (created; an earlier export is replaced only with ``force``).
    preset : {"full", "device"}, default="full"
        ``"device"`` refuses a model whose tables exceed 1 MB or whose state exceeds 192 KB
        (the :data:`DEVICE_BUDGET` of an STM32F4-class part).
    force : bool, default=False

    Returns
    -------
    ExportReport

    Raises
    ------
    ValueError
        For an unknown preset, or a model over the device budget (naming the sizes).
    OutputExistsError
        When ``out`` is taken (see above).
    ModelFormatError
        For a model the C library cannot express.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    if getattr(controller, "layers_", None) is None:
        raise ValueError("the controller is not fitted: fit or load one first")
    out = Path(out)
    _check_out(out, force)
    t = collect(controller)
    report = ExportReport(
        out=str(out), preset=preset, table_bytes=table_bytes(t),
        state_bytes=state_bytes(t.scalars), dim=int(t.scalars["DIM"]),
        n_adls=len(t.adl_names), n_rocket_models=len(t.rockets),
        n_features=sum(r.n_features for r in t.rockets), parts=table_parts(t))
    budget = PRESETS[preset]
    if budget is not None and (report.table_bytes > budget["flash_bytes"]
                               or report.state_bytes > budget["ram_bytes"]):
        raise ValueError(
            f"preset {preset!r}: the model needs {report.table_bytes / 1024:.0f} KB of tables "
            f"and {report.state_bytes / 1024:.0f} KB of state, the budget is "
            f"{budget['flash_bytes'] >> 10} KB and {budget['ram_bytes'] >> 10} KB; fit it "
            f"with dim={DEVICE_PARAMS['dim']}, n_kernels={DEVICE_PARAMS['n_kernels']} on every "
            f"{DEVICE_CHANNEL_STEP}th electrode (shared_control.device.DEVICE_PARAMS and "
            "DEVICE_CHANNEL_STEP, docs/device.md)")
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    src = resources.files("shared_control.device") / "c"
    for name in ("sc.h", "sc.c"):
        (out / name).write_text((src / name).read_text())
    (out / "sc_model.h").write_text(model_header(t))
    (out / "sc_model.c").write_text(model_source(t))
    idx = getattr(controller, "electrodes", None)
    manifest = {"report": asdict(report), "scalars": t.scalars,
                "electrodes": None if idx is None else [int(c) for c in idx],
                "adls": t.adl_names,
                "subtasks": t.subtask_names, "actuations": t.actuation_names,
                "rockets": [{"name": r.name, "window": r.window, "n_features": r.n_features,
                             "n_labels": r.n_labels} for r in t.rockets],
                "word_bits": 32}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1))
    return report
