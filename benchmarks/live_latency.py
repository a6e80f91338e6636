"""Latency of a live session: the last sample of a frame -> decision -> command on the ROB0142.

Fits a controller (D = 10,000, 10,000 MiniRocket kernels unless ``--dim`` / ``--n-kernels``)
on trials 0 and 1 of two ADLs of one synthetic subject, then publishes the held-out trial 2 of
``open_jar`` as raw 1 kHz EMG and accelerometer over LSL in real time (one 50-sample chunk
per 50 ms frame, as an amplifier sends them) and runs the live loop on it in the same process:
inlets -> frames (``data.mav``) -> ``ControllerSession.step`` -> the ROB0142 driver on the
firmware emulator's pseudo-terminal, recording to a temporary file. Per frame it takes:

- ``push``: the publisher pushed the frame's last sample (the amplifier's send);
- ``pull``: the live loop pulled it from the inlet;
- ``decided``: ``step`` returned;
- ``commanded``: the driver's ``actuate`` returned, i.e. the command was written to the
  serial port and the hand's reply read (an upper bound on the write).

Then the same frames, as recorded, go through a new session with nothing else running:
the bare ``step()``. The run happens in a network namespace of its own with only loopback up
(``unshare -rn``; LSL configured with ``ResolveScope = machine``, IPv6 off), so no packet
leaves the machine. Run::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/live_latency.py \
        --results benchmarks/results/live_latency.json

The last line is ``live_p50_ms=... live_p99_ms=... live_max_ms=... step_p50_ms=...
step_p99_ms=... step_max_ms=...``: live from the pull of the last sample to the decision,
beside the bare ``step()``. The line before gives push -> command. Target: live p99 at most
5 ms above the bare step's p99; no frame skipped or decided twice (checked, printed).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _provenance import commit, machine

LSL_CFG = "[ports]\nIPv6 = disable\n[multicast]\nResolveScope = machine\n"
_NETNS = ('ip link set lo up && [ "$(ip -o link | cut -d: -f2 | tr -d " ")" = "lo" ] || '
          '{ echo "network namespace has more than lo" >&2; exit 97; }; exec "$@"')


def _in_namespace(argv: list[str]) -> int:
    """Re-run this script inside a fresh network namespace with only loopback up."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        sys.exit("live_latency: needs unshare and ip (util-linux, iproute2) to run in a network "
                 "namespace of its own")
    tmp = Path(tempfile.mkdtemp(prefix="live-latency-"))
    cfg = tmp / "lsl.cfg"
    cfg.write_text(LSL_CFG, encoding="utf-8")
    env = dict(os.environ, LSLAPICFG=str(cfg), SC_LIVE_LATENCY_INSIDE="1")
    try:
        return subprocess.run(["unshare", "-rn", "sh", "-c", _NETNS, "sh", sys.executable,
                               __file__, *argv], env=env).returncode
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _stats(x_ms: np.ndarray) -> dict:
    return {"p50_ms": float(np.percentile(x_ms, 50)), "p99_ms": float(np.percentile(x_ms, 99)),
            "max_ms": float(x_ms.max()), "mean_ms": float(x_ms.mean()), "n": int(x_ms.size)}


def run(args: argparse.Namespace) -> dict:
    import pylsl

    from shared_control.control import SharedController
    from shared_control.data import default_profile
    from shared_control.data.synthetic import generate
    from shared_control.hardware import Rob0142Emulator
    from shared_control.live import (
        LiveOptions,
        LiveRunner,
        Recorder,
        Rob0142Hand,
        TrialPublisher,
        load_recording,
        open_stream,
    )

    profile = default_profile()
    adls = ["open_jar", "drink_from_cup"]
    t0 = time.perf_counter()
    ds = generate(profile, n_subjects=1, n_trials=3, seed=args.seed, adls=adls, raw=True,
                  raw_subset=[("S1", "open_jar", 2)])
    ctl = SharedController(profile, dim=args.dim, n_kernels=args.n_kernels,
                           random_state=0).fit(ds.select(trials=[0, 1]))
    ctl.warm_up()
    fit_s = time.perf_counter() - t0
    trial = ds.select(adl="open_jar", trials=[2]).trials[0]
    n = min(args.frames, trial.n_frames)
    print(f"fitted in {fit_s:.0f} s; streaming {n} frames of {trial.id} in real time "
          f"(raw EMG at {trial.raw_rate_hz:g} Hz, {trial.emg.shape[1]} channels)",
          file=sys.stderr, flush=True)

    pub = TrialPublisher(trial, prefix="bench", raw=True)
    push_s: dict[int, float] = {}
    per = round(pub.rate_hz * pub.period_s)

    def publish() -> None:
        # one chunk per frame, as an amplifier sends them, paced on the LSL clock
        pub.wait_for_consumers(30.0, pub.outlets[:3])
        time.sleep(0.5)
        start = pylsl.local_clock() + 0.05
        for k in range(n):
            t_end = start + (k + 1) * pub.period_s
            delay = t_end - pylsl.local_clock()
            if delay > 0:
                time.sleep(delay)
            rows = slice(k * per, (k + 1) * per)
            times = start + np.arange(k * per, (k + 1) * per) / pub.rate_hz
            pub.force.push_sample([0], start + k * pub.period_s)
            pub.acc.push_chunk(trial.raw_acc[rows].tolist(), float(times[-1]))
            pub.emg.push_chunk(trial.raw_emg[rows].tolist(), float(times[-1]))
            push_s[k] = time.perf_counter()

    rate = float(ctl.frame_rate_hz_)
    streams = {"emg": open_stream("emg", "--emg", "benchEMG", wait_s=10, n_channels=59,
                                  frame_rate_hz=rate),
               "acc": open_stream("acc", "--acc", "benchACC", wait_s=10, n_channels=3,
                                  frame_rate_hz=rate),
               "force": open_stream("force", "--force", "benchForceState", wait_s=10,
                                    n_channels=None, frame_rate_hz=rate)}
    tmp = Path(tempfile.mkdtemp(prefix="live-latency-rec-"))
    emu = Rob0142Emulator()
    port = emu.start()
    hand = Rob0142Hand(port, profile, period_s=1.0 / rate)
    rec = Recorder(tmp / "rec.h5", 59, rate, {r: (s.description.n_channels, {})
                                               for r, s in streams.items()}, {"bench": True})
    runner = LiveRunner(ctl, streams, hand, recorder=rec,
                        options=LiveOptions(max_frames=n, idle_exit_s=5.0), keep_decisions=True)
    th = threading.Thread(target=publish, daemon=True)
    th.start()
    try:
        summary = runner.run()
    finally:
        time.sleep(0.3)  # the hand thread sends the last command
        runner.close()
        emu.stop()
    recording = load_recording(tmp / "rec.h5")
    shutil.rmtree(tmp, ignore_errors=True)

    idx = recording.frames["index"]
    arrived = recording.frames["arrived_s"]
    frames_ok = bool(len(idx) == n and (np.diff(idx) == 1).all() and idx[0] == 0)
    decided_once = len({d.frame for d in recording.decisions}) == len(recording.decisions) == n
    commanded = dict(hand.sent)
    live_ms = summary.decide_ms
    cmd_ms = np.array([(commanded[d.frame] - arrived[i]) * 1000.0
                       for i, d in enumerate(recording.decisions) if d.frame in commanded])
    push_cmd_ms = np.array([(commanded[d.frame] - push_s[int(idx[i])]) * 1000.0
                            for i, d in enumerate(recording.decisions)
                            if d.frame in commanded and int(idx[i]) in push_s])
    transport_ms = np.array([(arrived[i] - push_s[int(k)]) * 1000.0
                             for i, k in enumerate(idx) if int(k) in push_s])

    # the bare step() on the same frames, nothing else running
    session = ctl.session()
    fr = recording.frames
    bare = []
    for i in range(len(idx)):
        a = time.perf_counter()
        session.step(fr["emg"][i], fr["acc"][i], str(fr["force_state"][i]),
                     timestamp_s=float(fr["timestamp_s"][i]))
        bare.append((time.perf_counter() - a) * 1000.0)
    bare_ms = np.asarray(bare)
    return {
        "script": "benchmarks/live_latency.py", "argv": sys.argv[1:], "commit": commit(),
        "machine": machine(),
        "setup": {"dim": args.dim, "n_kernels": args.n_kernels, "frames": n,
                  "trial": trial.id, "emg": f"raw {trial.raw_rate_hz:g} Hz, 59 channels, "
                  "one 50-sample chunk per frame", "hand": "ROB0142 driver on the firmware "
                  "emulator (pty)", "recording": True, "fit_s": fit_s},
        "frames_stepped": len(idx), "no_frame_skipped": frames_ok,
        "no_frame_decided_twice": decided_once,
        "frames_commanded": len(commanded), "hand_errors": int(hand.errors),
        "pull_to_decision": _stats(live_ms),
        "pull_to_command": _stats(cmd_ms),
        "push_to_command": _stats(push_cmd_ms),
        "push_to_pull": _stats(transport_ms),
        "live_step_only": _stats(summary.step_ms),
        "bare_step": _stats(bare_ms),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=10_000)
    ap.add_argument("--n-kernels", type=int, default=10_000)
    ap.add_argument("--frames", type=int, default=1200, help="frames to stream (20 per s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--results", type=Path, default=None, help="write the figures (JSON)")
    args = ap.parse_args()
    if os.environ.get("SC_LIVE_LATENCY_INSIDE") != "1":
        return _in_namespace(sys.argv[1:])
    r = run(args)
    if args.results is not None:
        args.results.write_text(json.dumps(r, indent=1) + "\n", encoding="utf-8")
    print(f"frames stepped {r['frames_stepped']}, none skipped: {r['no_frame_skipped']}, none "
          f"decided twice: {r['no_frame_decided_twice']}; commanded {r['frames_commanded']}, "
          f"hand errors {r['hand_errors']}")
    for name in ("push_to_pull", "pull_to_decision", "pull_to_command", "push_to_command",
                 "live_step_only", "bare_step"):
        s = r[name]
        print(f"{name:17s} p50 {s['p50_ms']:7.3f} ms  p99 {s['p99_ms']:7.3f} ms  "
              f"max {s['max_ms']:7.3f} ms  (n={s['n']})")
    pc = r["push_to_command"]
    print(f"push_to_command_p50_ms={pc['p50_ms']:.3f} push_to_command_p99_ms={pc['p99_ms']:.3f} "
          f"push_to_command_max_ms={pc['max_ms']:.3f}")
    lv, st = r["pull_to_decision"], r["bare_step"]
    print(f"live_p50_ms={lv['p50_ms']:.3f} live_p99_ms={lv['p99_ms']:.3f} "
          f"live_max_ms={lv['max_ms']:.3f} step_p50_ms={st['p50_ms']:.3f} "
          f"step_p99_ms={st['p99_ms']:.3f} step_max_ms={st['max_ms']:.3f}")
    sys.stdout.flush()
    os._exit(0)  # no waiting on LSL's threads


if __name__ == "__main__":
    sys.exit(main())
