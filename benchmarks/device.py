"""The exported C library against the Python controller: sizes, instructions, host speed.

For the ``full`` model (D = 10,000, 10,000 MiniRocket kernels, every electrode) and the
``device`` preset (the ``dim``, ``n_kernels``, ``channel_step`` and ``acc_features`` that
``benchmarks/device_preset.py`` chose, read from ``benchmarks/results/device_preset.json``,
and the ``refill_frames`` of ``benchmarks/device_refill.py``, from
``benchmarks/results/device_refill.json``):
fits a controller on trials 0-3 of one synthetic twin subject (the preset's electrodes only:
``Dataset.select_channels``), exports it (``shared-control export``), and measures

- flash and RAM: ``arm-none-eabi-size`` of the library's objects built for the Cortex-M4
  (Thumb-2, hard float, ``-Os`` and ``-O2``; flash = code + tables), RAM = ``sizeof(sc_state)``;
- instructions per decision: the harness runs the first ``--frames`` frames of every
  held-out trial (one per ADL, back to back in one stream: every ADL's classifiers and the
  changes between them) through ``sc_step`` on QEMU's ``mps2-an386`` with
  ``-icount shift=0`` and counts each frame's instructions with SysTick; the figure is the
  heaviest frame, also given per trial (``insns_by_trial``), for the frames a trial's ADL
  was tracked steadily (no new ADL within the 300 frames before), and for the sub-task
  classification frames by the tracked ADL (median and heaviest); for the ``device`` preset
  the same stream of each other subject's own fit and held-out trials also runs at ``-O2``
  (``--subjects``, default 4: ``other_subjects_O2``), and the last line's
  ``insns_per_decision`` is the heaviest frame over every subject; ``est_ms_at_168mhz`` =
  instructions x CPI / 168 MHz with ``--cpi`` (default 1.3, stated in the output and in
  docs/device.md);
- host speed, side by side in one run: ``sc_step`` (ctypes call included) and
  ``ControllerSession.step`` over the same held-out frames, alternating trial by trial, in
  microseconds per frame (mean);
- accuracies: the per-frame actuation accuracy of both fits on the held-out twin trials, from
  ``benchmarks/results/device_preset.json`` (the Python controller with those parameters).

Run::

    NUMBA_CACHE_DIR=.numba-cache nice -n 10 .venv/bin/python benchmarks/device.py \\
        --results benchmarks/results/device.json

The last two lines are, for ``full`` and then ``device``:
``flash_kb= ram_kb= insns_per_decision= est_ms_at_168mhz= host_us_per_step_c=
host_us_per_step_py= same_decision= acc_full= acc_device=`` (``same_decision``: the share
of held-out frames on which ``sc_step``'s decision, actuation, safe flag, ADL, sub-tasks,
reasons and rest, equals ``ControllerSession.step``'s; the differing frames are listed in the
results file).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _provenance import ROOT, commit, machine
from shared_control import device as cross
from shared_control.control import SharedController
from shared_control.data import FORCE_STATES, default_profile
from shared_control.data.synthetic import generate
from shared_control.device import HostLibrary, export_controller
from shared_control.device._host import reason_names

PRESET_RESULTS = ROOT / "benchmarks" / "results" / "device_preset.json"
REFILL_RESULTS = ROOT / "benchmarks" / "results" / "device_refill.json"
MHZ = 168.0


def _time_py(ctl, trial) -> tuple[float, list]:
    s = ctl.session()
    clock = time.perf_counter
    out = []
    t0 = clock()
    for t in range(trial.n_frames):
        out.append(s.step(trial.emg[t], trial.acc[t], trial.force_state[t]))
    return clock() - t0, out


def _time_c(lib, trial) -> tuple[float, list]:
    force = [FORCE_STATES.index(f) for f in trial.force_state]
    lib.reset()
    clock = time.perf_counter
    out = []
    t0 = clock()
    for t in range(trial.n_frames):
        out.append(lib.step(trial.emg[t], trial.acc[t], force[t])[1])
    return clock() - t0, out


def _fields_py(d) -> tuple:
    """What both decisions hold: actuation, safe, ADL, sub-task, last sub-task, reasons,
    resting."""
    return (d.actuation, d.safe, d.adl, d.subtask, d.last_subtask, sorted(d.reasons),
            d.resting)


def _fields_c(lib, d) -> tuple:
    m = lib.manifest
    sub = m["subtasks"][d.adl] if d.adl >= 0 else []
    return (m["actuations"][d.actuation], bool(d.safe), m["adls"][d.adl] if d.adl >= 0 else None,
            sub[d.subtask] if d.subtask >= 0 else None,
            sub[d.last_subtask] if d.last_subtask >= 0 else None,
            sorted(reason_names(d.reasons)), bool(d.resting))


def _model(layers, name: str):
    if name == "acc_adl":
        return layers.acc_adl_model
    kind, adl = name.split("/")
    m = layers.per_adl[adl]
    return m.subtask if kind == "subtask" else m.recent


def score_errors(ctl, lib, trials, step: int = 9) -> dict:
    """Largest relative error (to the largest |score| of the window) of the linear scores of
    every classifier: the C library's fixed-point map, and float32 weights (the folded
    ``coef / scale`` and offset rounded to float32, summed in float64: the best float32
    weights can do)."""
    out = {}
    for mi, info in enumerate(lib.manifest["rockets"]):
        m = _model(ctl.layers_, info["name"])
        w = info["window"]
        wins = np.stack([t.acc[e - w: e].T for t in trials
                         for e in range(w, t.n_frames + 1, step)])
        feats, ref = m.transform(wins), m.decision(wins)
        coef_t = m.coef.T / m.scale[:, None]
        off = m.intercept - (m.mean / m.scale) @ m.coef.T
        f32 = feats.astype(np.float64) @ coef_t.astype(np.float32).astype(np.float64) \
            + off.astype(np.float32)
        c = np.stack([lib.rocket_window(mi, x)[1][: ref.shape[1]] for x in wins])
        scale = np.abs(ref).max(axis=1)
        out[info["name"]] = {
            "windows": int(wins.shape[0]),
            "fixed_point_max_rel": float((np.abs(c - ref).max(axis=1) / scale).max()),
            "float32_weights_max_rel": float((np.abs(f32 - ref).max(axis=1) / scale).max()),
            "same_labels": bool(np.array_equal(c.argmax(1), ref.argmax(1)))
            if ref.shape[1] > 1 else bool(np.array_equal(c[:, 0] > 0, ref[:, 0] > 0))}
    return out


def tiny_score_errors(tmp: Path) -> dict:
    """:func:`score_errors` of the tests' tiny controller (``tests/conftest.py``: D = 1024,
    168 kernels, ``open_jar`` and ``drink_from_cup``, fitted on trials 0 and 1, scored on
    trial 2), whose binary accelerometer ADL classifier is the hardest case for float32."""
    profile = default_profile()
    data = generate(profile, n_subjects=1, n_trials=3, seed=0,
                    adls=["open_jar", "drink_from_cup"])
    ctl = SharedController(profile, dim=1024, n_kernels=168, random_state=0)
    ctl.fit(data.select(trials=[0, 1]))
    export_controller(ctl, tmp / "tiny" / "c")
    lib = HostLibrary(tmp / "tiny" / "c", tmp / "tiny" / "host")
    return score_errors(ctl, lib, data.select(trials=[2]).trials)


def measure(name: str, params: dict, data, tmp: Path, args) -> dict:
    """Every figure of one preset."""
    profile = default_profile()
    params = dict(params)
    step = params.pop("channel_step", 1)
    if step > 1:
        data = data.select_channels(range(0, data.trials[0].emg.shape[1], step))
    t0 = time.perf_counter()
    ctl = SharedController(profile, random_state=0, **params)
    ctl.fit(data.select(trials=[0, 1, 2, 3]))
    fit_s = time.perf_counter() - t0
    ctl.warm_up()
    report = export_controller(ctl, tmp / name / "c")
    lib = HostLibrary(tmp / name / "c", tmp / name / "host")
    held = data.select(trials=[4]).trials
    py_s = c_s = 0.0
    n = same = same_act = 0
    differ = []
    for trial in held:  # alternating, so both see the same machine load
        dt, py_d = _time_py(ctl, trial)
        py_s += dt
        dt, c_d = _time_c(lib, trial)
        c_s += dt
        n += trial.n_frames
        for t, (a, b) in enumerate(zip(py_d, c_d, strict=True)):
            fa, fb = _fields_py(a), _fields_c(lib, b)
            same += fa == fb
            same_act += fa[0] == fb[0]
            if fa != fb:
                differ.append({"trial": trial.id, "frame": t, "python": list(fa),
                               "c": list(fb), "python_confidences": [
                                   a.adl_confidence, a.subtask_confidence,
                                   a.intent_confidence],
                               "c_confidences": [b.adl_confidence, b.subtask_confidence,
                                                 b.intent_confidence]})
    row = {"preset": name, "params": params | {"channel_step": step},
           "n_channels": int(data.trials[0].emg.shape[1]), "fit_s": fit_s,
           "table_bytes": report.table_bytes,
           "state_bytes": report.state_bytes, "n_features": report.n_features,
           "host_frames": n, "host_us_per_step_py": 1e6 * py_s / n,
           "host_us_per_step_c": 1e6 * c_s / n, "same_decision_as_session": same / n,
           "same_actuation_as_session": same_act / n, "differing_frames": differ[:50],
           "table_parts": report.parts, "score_errors": score_errors(ctl, lib, held),
           "cortex_m4": {}}
    cut = [(t, min(args.frames, t.n_frames)) for t in held]
    emg, acc, force = _stream(held, args.frames)
    owner = np.concatenate([np.full(k, i) for i, (_, k) in enumerate(cut)])
    vec = tmp / name / "vectors.h"
    cross.write_vectors(vec, emg, acc, force)
    lib.reset()
    want = []
    for t in range(len(force)):
        r, d = lib.step(emg[t], acc[t], int(force[t]))
        want.append([r, d.adl, d.subtask, d.last_subtask, d.actuation, d.safe, d.reasons,
                     d.resting, d.recalled, d.work])
    want = np.array(want)
    for opt in ("-Os", "-O2"):
        b = cross.cross_build(tmp / name / "c", vec, tmp / name / f"arm{opt}", opt)
        entry = {"library_text": b.library_text, "library_data": b.library_data,
                 "library_bss": b.library_bss, "flash_bytes": b.flash_bytes}
        try:
            run = cross.parse_run(cross.run_qemu(b.elf, timeout_s=args.qemu_timeout))
        except RuntimeError as exc:
            entry["qemu_error"] = str(exc)[:500]
        else:
            insns = run.step_insns()
            work = run.decisions[:, 9]
            adl = run.decisions[:, 1]
            # frames whose tracked ADL has not changed for the 300 frames before (no refill
            # or first query of a new ADL's classifiers in reach)
            steady = np.array([t >= 300 and (adl[t - 300: t + 1] == adl[t]).all()
                               and adl[t] >= 0 for t in range(len(adl))])
            entry.update({
                "stream": {"frames": len(force), "trials": [t.id for t, _ in cut],
                           "frames_per_trial": args.frames},
                "insns_by_trial": {t.id: int(insns[owner == i].max())
                                   for i, (t, _) in enumerate(cut)},
                "insns_steady": int(insns[steady].max()) if steady.any() else None,
                "steady_frames": int(steady.sum()),
                # the sub-task classification frames by the ADL the session tracked then
                "classification_by_tracked_adl": {
                    lib.manifest["adls"][a]: {
                        "frames": int(((adl == a) & (work == 4)).sum()),
                        "median": int(np.median(insns[(adl == a) & (work == 4)])),
                        "max": int(insns[(adl == a) & (work == 4)].max())}
                    for a in sorted(set(adl[work == 4].tolist())) if a >= 0},
                "same_decisions_as_host": bool(np.array_equal(run.decisions[:, :10], want)),
                "insns_per_decision": int(insns.max()),
                "insns_emg_only_frame": int(np.median(insns[work == 0])) if (work == 0).any()
                else None,
                # with the typical frame of each kind (the heaviest can be a one-off: a
                # stream's first query of a full window computes its edges, later pushes keep
                # them)
                **by_work(insns, work),
                "insns_every_kernel_once": run.full_decision_insns,
                "state_bytes_on_device": run.state_bytes})
        row["cortex_m4"][opt] = entry
        print(f"{name} {opt}: {entry}", flush=True)
    return row


def _stream(held, frames: int):
    """The first ``frames`` frames of each held-out trial, back to back."""
    cut = [(t, min(frames, t.n_frames)) for t in held]
    emg = np.concatenate([t.emg[:k] for t, k in cut])
    acc = np.concatenate([t.acc[:k] for t, k in cut])
    force = np.array([FORCE_STATES.index(f) for t, k in cut for f in t.force_state[:k]])
    return emg, acc, force


def by_work(insns: np.ndarray, work: np.ndarray) -> dict:
    """Each kind of frame's heaviest and median instructions (by its ``work`` bits)."""
    kinds = sorted(set(work.tolist()))
    return {"insns_by_work": {str(int(w)): int(insns[work == w].max()) for w in kinds},
            "insns_median_by_work": {str(int(w)): int(np.median(insns[work == w]))
                                     for w in kinds}}


def run_on_qemu(ctl, held, frames: int, build: Path, timeout_s: float):
    """Export ``ctl``, build it at ``-O2`` with the stream of :func:`_stream` of the trials
    ``held`` and run it on QEMU; returns the parsed run."""
    export_controller(ctl, build / "c")
    cross.write_vectors(build / "vectors.h", *_stream(held, frames))
    b = cross.cross_build(build / "c", build / "vectors.h", build / "arm", "-O2")
    return cross.parse_run(cross.run_qemu(b.elf, timeout_s=timeout_s))


def other_subjects(params: dict, data, tmp: Path, args) -> dict:
    """The heaviest frame (``-O2``) of every other twin subject's fit of the preset, on the
    same stream of its own held-out trials: the figure of one fit is not the preset's."""
    profile = default_profile()
    params = dict(params)
    step = params.pop("channel_step", 1)
    if step > 1:
        data = data.select_channels(range(0, data.trials[0].emg.shape[1], step))
    out = {}
    for subject in data.subjects[1:]:
        sub = data.select(subject=subject)
        ctl = SharedController(profile, random_state=0, **params)
        ctl.fit(sub.select(trials=[0, 1, 2, 3]))
        run = run_on_qemu(ctl, sub.select(trials=[4]).trials, args.frames,
                          tmp / f"subject_{subject}", args.qemu_timeout)
        insns = run.step_insns()
        out[subject] = {"frames": len(insns), "insns_per_decision": int(insns.max()),
                        **by_work(insns, run.decisions[:, 9])}
        print(f"device, subject {subject}, -O2: {out[subject]}", flush=True)
    return out


def _line(row: dict, acc: dict, cpi: float) -> str:
    m4 = row["cortex_m4"]["-O2"]
    insns = m4.get("insns_per_decision")
    others = [v["insns_per_decision"] for v in row.get("other_subjects_O2", {}).values()]
    if insns is not None and others:
        insns = max(insns, *others)  # the heaviest frame of every subject's fit
    est = "nan" if insns is None else f"{insns * cpi / (MHZ * 1e3):.2f}"
    return (f"flash_kb={m4['flash_bytes'] / 1024:.1f} ram_kb={row['state_bytes'] / 1024:.1f} "
            f"insns_per_decision={insns} est_ms_at_168mhz={est} "
            f"host_us_per_step_c={row['host_us_per_step_c']:.1f} "
            f"host_us_per_step_py={row['host_us_per_step_py']:.1f} "
            f"same_decision={row['same_decision_as_session']:.4f} "
            f"acc_full={acc['full']:.4f} acc_device={acc['device']:.4f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, help="write the JSON results here")
    # 600 frames of each trial: the 100-frame window, then ADL recognitions (every 40
    # frames) on every phase of the 3-frame classifier period, twice over
    ap.add_argument("--frames", type=int, default=600,
                    help="frames of each held-out trial run on QEMU")
    ap.add_argument("--cpi", type=float, default=1.3,
                    help="cycles per instruction assumed for the Cortex-M4 estimate")
    ap.add_argument("--qemu-timeout", type=float, default=900.0)
    ap.add_argument("--presets", default="full,device",
                    help="comma-separated presets to measure (full, device)")
    ap.add_argument("--subjects", type=int, default=4,
                    help="twin subjects whose device fit runs on QEMU (-O2); the first gets "
                    "every figure")
    args = ap.parse_args(argv)
    why = cross.cross_tools()
    if why is not None:
        print(f"Cortex-M4 tools: {why}")
        return 2
    chosen = json.loads(PRESET_RESULTS.read_text())
    preset = chosen["preset"]

    def key(r: dict) -> tuple:
        return (r["dim"], r["n_kernels"], r.get("channel_step", 1), r.get("acc_features", "auto"))

    rows_by = {key(r): r for r in chosen["rows"]}
    acc = {"full": rows_by[(10_000, 10_000, 1, "auto")]["accuracy"],
           "device": rows_by[key(preset)]["accuracy"]}
    refill = json.loads(REFILL_RESULTS.read_text())["refill_frames"] \
        if REFILL_RESULTS.is_file() else 0
    everyone = generate(default_profile(), n_subjects=args.subjects, n_trials=5, seed=0)
    data = everyone.select(subject=everyone.subjects[0])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tiny = tiny_score_errors(Path(tmp))
        for name, params in (("full", {"dim": 10_000, "n_kernels": 10_000}),
                             ("device", {"dim": preset["dim"],
                                         "n_kernels": preset["n_kernels"],
                                         "acc_features": preset.get("acc_features", "auto"),
                                         "refill_frames": refill,
                                         "channel_step": preset.get("channel_step", 1)})):
            if name in args.presets.split(","):
                rows.append(measure(name, params, data, Path(tmp), args))
                if name == "device" and args.subjects > 1:
                    rows[-1]["other_subjects_O2"] = other_subjects(params, everyone,
                                                                   Path(tmp), args)
    result = {"script": "benchmarks/device.py", "argv": sys.argv[1:], "commit": commit(),
              "machine": machine(), "cpi": args.cpi, "mhz": MHZ, "accuracy": acc,
              "accuracy_source": "benchmarks/results/device_preset.json", "rows": rows,
              "tiny_score_errors": tiny}
    if args.results:
        args.results.write_text(json.dumps(result, indent=1) + "\n")
    print(f"CPI assumed: {args.cpi}; est_ms_at_168mhz = insns_per_decision x CPI / 168 MHz")
    for row in rows:
        print(_line(row, acc, args.cpi))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
