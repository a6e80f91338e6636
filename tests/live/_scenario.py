"""One live scenario, run by the tests inside a network namespace of its own (see conftest).

    python _scenario.py NAME MODEL_DIR TRIAL_FILE WORK_DIR

Publishes the trial (MAV frames, accelerometer and force-state indices, as ``stream --emg
mav`` does) with the fault NAME injected, runs ``shared-control live`` on it and writes
``WORK_DIR/result.json`` (exit codes, standard error, emulator commands); the recordings are
``WORK_DIR/rec.h5`` and ``rec.live.h5``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pylsl

from shared_control.data import FORCE_STATES, Dataset
from shared_control.live import pressure_of

FAULT_AT = 160  # the frame where the fault starts
STALL_S = 2.0
JUMP_BACK_S = 30.0
NAN_FRAMES = 6


class Publisher:
    """The trial as LSL outlets (names ``tEMG``, ``tACC``, ``tForce``), with one fault."""

    def __init__(self, trial, fault: str, n_emg: int | None = None,
                 pressure: bool = False) -> None:
        self.trial, self.fault = trial, fault
        n = trial.emg.shape[1] if n_emg is None else n_emg
        rate = trial.frame_rate_hz

        def outlet(name: str, typ: str, k: int, fmt) -> pylsl.StreamOutlet:
            info = pylsl.StreamInfo(name, typ, k, rate, fmt, f"scenario-{name}")
            return pylsl.StreamOutlet(info, chunk_size=0, max_buffered=360)

        self.emg = outlet("tEMG", "EMG", n, pylsl.cf_double64)
        self.acc = outlet("tACC", "Accelerometer", 3, pylsl.cf_double64)
        self.pressure = pressure_of(trial.force_state) if pressure else None
        self.force = (outlet("tForce", "Pressure", 5, pylsl.cf_double64) if pressure
                      else outlet("tForce", "ForceState", 1, pylsl.cf_int32))
        self.n_emg = n
        self.pushed = 0
        self.done = threading.Event()
        self.pace_after: int | None = None  # push in real time from this frame on
        self.pace_until: int | None = None  # ... up to this one

    def run(self) -> None:
        for o in (self.emg, self.acc, self.force):
            if not o.wait_for_consumers(30.0):
                self.done.set()
                return
        time.sleep(0.3)
        t = self.trial
        period = 1.0 / t.frame_rate_hz
        start = pylsl.local_clock() + 0.05
        offset = 0.0
        for k in range(t.n_frames):
            if self.fault == "stall" and k == FAULT_AT:
                time.sleep(STALL_S)
                offset += STALL_S
            if self.fault == "jump" and k == FAULT_AT:
                offset -= JUMP_BACK_S
            if (self.pace_after is not None and k >= self.pace_after
                    and (self.pace_until is None or k < self.pace_until)):
                time.sleep(period)
            ts = start + k * period + offset
            emg = np.resize(t.emg[k], self.n_emg)
            if self.fault == "nan" and FAULT_AT <= k < FAULT_AT + NAN_FRAMES:
                emg = np.full(self.n_emg, np.nan)
            if self.pressure is not None:
                self.force.push_sample(self.pressure[k].tolist(), ts)
            else:
                self.force.push_sample([FORCE_STATES.index(str(t.force_state[k]))], ts)
            self.acc.push_sample(t.acc[k].tolist(), ts)
            self.emg.push_sample(emg.tolist(), ts)
            self.pushed = k + 1
        self.done.set()


def live_args(model: str, work: Path, *extra: str) -> list[str]:
    return ["live", "--model", model, "--emg", "tEMG", "--acc", "tACC", "--force", "tForce",
            "--record", str(work / "rec.h5"), "--wait-s", "20", "--every", "1000", *extra]


def in_process(model: str, work: Path, pub: Publisher, *extra: str) -> int:
    from shared_control.cli import main

    th = threading.Thread(target=pub.run, daemon=True)
    th.start()
    return main(live_args(model, work, *extra))


def main() -> int:
    name, model, trial_file, work = sys.argv[1], sys.argv[2], sys.argv[3], Path(sys.argv[4])
    trial = Dataset.load(trial_file).trials[0]
    result: dict = {"name": name, "n_frames": trial.n_frames}
    n = trial.n_frames

    if name in ("equivalence", "markers"):
        sc = [sys.executable, "-m", "shared_control.cli"]
        labels = ["--truth", "eqTruth"] if name == "equivalence" else ["--markers", "eqTruth"]
        stream = subprocess.Popen([*sc, "stream", "--replay", trial_file, "--trial", "0",
                                   "--emg", "mav", "--prefix", "eq", "--wait-s", "30"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        live = subprocess.run([*sc, "live", "--model", model, "--emg", "eqEMG", "--acc",
                               "eqACC", "--force", "eqForceState", "--hand", "none",
                               "--record", str(work / "rec.h5"), "--idle-exit-s", "1.5",
                               "--adl", "open_jar", "--max-lag-s", "2", *labels,
                               "--wait-s", "20"], capture_output=True, text=True, timeout=100)
        _out, err = stream.communicate(timeout=60)
        result |= {"live_rc": live.returncode, "live_stderr": live.stderr,
                   "live_stdout": live.stdout, "stream_rc": stream.returncode,
                   "stream_stderr": err}
    elif name == "mismatch":
        pub = Publisher(trial, "none", n_emg=trial.emg.shape[1] - 3)
        import contextlib
        import io

        from shared_control.cli import main as cli

        buf = io.StringIO()
        with contextlib.redirect_stderr(buf):
            rc = cli(live_args(model, work))
        result |= {"live_rc": rc, "live_stderr": buf.getvalue(), "n_emg": pub.n_emg}
    elif name in ("stall", "jump", "nan"):
        pub = Publisher(trial, name)
        extra = ["--hand", "sim" if name == "jump" else "none"]
        if name == "nan":
            try:
                import rerun  # noqa: F401

                extra += ["--view", "--view-save", str(work / "rec.rrd")]
            except ImportError:
                pass
        rc = in_process(model, work, pub, *extra, "--max-frames", str(n), "--idle-exit-s", "4")
        result |= {"live_rc": rc}
    elif name in ("mute", "sigterm"):
        from shared_control.data import default_profile
        from shared_control.hardware import Rob0142, Rob0142Emulator

        emu = Rob0142Emulator()
        port = emu.start()
        pub = Publisher(trial, "none")
        if name == "mute":
            pub.pace_after, pub.pace_until = FAULT_AT - 10, FAULT_AT + 80

            def mute() -> None:
                while pub.pushed < FAULT_AT and not pub.done.is_set():
                    time.sleep(0.01)
                emu.mute = True
                time.sleep(1.5)
                emu.mute = False

            threading.Thread(target=mute, daemon=True).start()
            t0 = time.monotonic()
            rc = in_process(model, work, pub, "--hand", f"rob0142:{port}", "--max-frames",
                            str(n), "--idle-exit-s", "4")
            result |= {"live_rc": rc, "seconds": time.monotonic() - t0}
        else:
            pub.pace_after = 100
            th = threading.Thread(target=pub.run, daemon=True)
            th.start()
            live = subprocess.Popen([sys.executable, "-m", "shared_control.cli",
                                     *live_args(model, work, "--hand", f"rob0142:{port}")],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            while pub.pushed < 140 and not pub.done.is_set() and live.poll() is None:
                time.sleep(0.01)
            time.sleep(0.5)
            result["pushed_at_term"] = pub.pushed
            live.send_signal(signal.SIGTERM)
            _out, err = live.communicate(timeout=30)
            result |= {"live_rc": live.returncode, "live_stderr": err}
        time.sleep(0.2)
        safe = Rob0142(port, profile=default_profile(), connect=False).safe_angles
        result["commands"] = [[c.kind, list(c.angles)] for c in emu.commands()]
        result["safe_angles"] = list(safe)
        emu.stop()
    elif name == "pressure":
        from shared_control.cli import main as cli

        info = pylsl.StreamInfo("tPressure", "Pressure", 5, 20.0, pylsl.cf_double64, "tp")
        cal = pylsl.StreamOutlet(info)

        grip = threading.Event()
        done = threading.Event()

        class Tee:  # the user follows the prompts on standard error
            def write(self, text: str) -> int:
                if "close the hand" in text:
                    grip.set()
                return sys.__stderr__.write(text)

            def flush(self) -> None:
                sys.__stderr__.flush()

        def rest_then_grip() -> None:
            cal.wait_for_consumers(30.0)
            rng = np.random.default_rng(0)
            while not done.is_set():  # at rest, then a 6 N grip when asked, in real time
                level = 6.0 if grip.is_set() else 0.0
                cal.push_sample((level + np.abs(rng.normal(0, 0.01, 5))).tolist())
                time.sleep(0.05)

        threading.Thread(target=rest_then_grip, daemon=True).start()
        sys.stderr = Tee()
        calibration = work / "cal.json"
        result["calibrate_rc"] = cli(["live", "--model", model, "--force", "tPressure",
                                      "--calibrate-force", "--calibrate-s", "1",
                                      "--force-calibration", str(calibration)])
        done.set()
        sys.stderr = sys.__stderr__
        pub = Publisher(trial, "none", pressure=True)
        result["live_rc"] = in_process(model, work, pub, "--hand", "none", "--max-frames",
                                       str(n), "--force-calibration", str(calibration))
    else:
        raise SystemExit(f"unknown scenario {name}")
    (work / "result.json").write_text(json.dumps(result), encoding="utf-8")
    os._exit(0)  # no waiting on LSL threads


if __name__ == "__main__":
    main()
