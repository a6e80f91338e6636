"""The real sketch (rob0142.ino + protocol.h), compiled with g++ against stub Arduino headers,
answers a long script of good, damaged and badly timed frames byte for byte like the Python
FirmwareModel that the emulator serves.  Skipped when g++ is not installed."""

from __future__ import annotations

import random
import shutil
import subprocess
from pathlib import Path

import pytest

from shared_control.hardware import FirmwareModel, encode_frame, encode_set
from shared_control.hardware._protocol import MAX_LINE

ROOT = Path(__file__).resolve().parents[2]
SKETCH = ROOT / "firmware" / "rob0142" / "rob0142.ino"
HOST = Path(__file__).resolve().parent / "firmware_host"
GXX = shutil.which("g++")

pytestmark = pytest.mark.skipif(GXX is None, reason="g++ is not installed")


@pytest.fixture(scope="module")
def harness(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("rob0142") / "harness"
    cmd = [
        GXX, "-std=c++11", "-O1", "-Wall", "-Wextra", "-Werror", "-pedantic",
        "-I", str(HOST), "-I", str(SKETCH.parent), "-include", "Arduino.h",
        "-x", "c++", str(SKETCH), "-x", "c++", str(HOST / "harness.cpp"), "-o", str(exe),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return exe


def run_harness(exe: Path, boot_ms: int, records: list[str]) -> str:
    done = subprocess.run(
        [str(exe), str(boot_ms)], input="\n".join(records) + "\n",
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def make_script(seed: int, boot_ms: int) -> list[tuple[int, bytes]]:
    """Timed byte chunks: commands, damaged frames, splits, floods and pauses."""
    rng = random.Random(seed)
    t = boot_ms
    script: list[tuple[int, bytes]] = []
    pending = b""
    for _ in range(500):
        t += rng.choice([0, 1, 3, 10, 25, 60, 140, 499, 500, 520, 1500])
        kind = rng.random()
        seq = rng.randrange(1000)
        if kind < 0.35:
            data = encode_set([rng.randint(0, 180) for _ in range(5)], seq)
        elif kind < 0.5:
            data = encode_frame(f"{rng.choice('RPL')},{rng.choice([seq, f'{seq % 10:03d}'])}")
        elif kind < 0.62:  # one flipped bit anywhere but the newline
            frame = bytearray(encode_set([rng.randint(0, 180) for _ in range(5)], seq))
            frame[rng.randrange(len(frame) - 1)] ^= 1 << rng.randrange(7)
            data = bytes(frame)
        elif kind < 0.7:
            data = encode_frame(rng.choice(
                ["S,1,2,3", "S,9,200,0,0,0,0", "X", "X,4", ",", ",5", "P,1,1", "P", "R", "L",
                 "S,1,2,3,4,5", "S,7,1,2,3,4,5,6", "S,7,01,2,3,4,0005", "S,7", "S,7,", "P,",
                 "P,1000", "L,x", "R,-1", "S,1234,1,2,3,4,5", "PP,3", "S,3,1,2,3,4,"]))
        elif kind < 0.75:
            data = bytes(rng.randrange(256) for _ in range(rng.randint(1, 20))) + b"\n"
        elif kind < 0.8:
            data = b"S" * rng.randint(MAX_LINE - 2, 3 * MAX_LINE) + b"\r\n"
        elif kind < 0.85:
            data = rng.choice([b"\n", b"\r\n", b"R,5*4B\r\n", b"r,5*6B\n", b"R,5*4\n",
                               b"R*52\n"])
        else:
            data = b""  # time passes
        data = pending + data
        pending = b""
        if data and rng.random() < 0.15:  # split a line across two loop() passes
            cut = rng.randrange(len(data))
            data, pending = data[:cut], data[cut:]
        script.append((t & 0xFFFFFFFF, data))
    return script


@pytest.mark.parametrize(("seed", "boot_ms"), [(0, 0), (1, 12345), (2, 2**32 - 3000)])
def test_sketch_and_model_answer_alike(harness, seed, boot_ms):
    script = make_script(seed, boot_ms)
    model = FirmwareModel(now_ms=boot_ms)
    expected = b"".join(b"".join(model.feed(data, t)) for t, data in script)
    got = run_harness(harness, boot_ms, [f"{t} {data.hex()}" for t, data in script])
    exp_lines, got_lines = expected.decode("ascii").splitlines(), got.splitlines()
    assert len(exp_lines) > 300  # the script exercised the parser, not just the clock
    for i, (e, g) in enumerate(zip(exp_lines, got_lines, strict=False)):
        assert g == e, f"reply {i} differs: sketch {g!r}, model {e!r}"
    assert len(got_lines) == len(exp_lines)
    kinds = {line.split("*")[0].split(",")[1] for line in exp_lines}
    assert {"P", "R", "L", "S", "CKSUM", "FRAME", "CHAR", "LONG", "CMD", "ARGS", "RANGE"} <= kinds
    # Errors with and without the echoed sequence number.
    bodies = [line.split("*")[0] for line in exp_lines if line.startswith("ERR")]
    shapes = {(body.split(",")[1], body.count(",")) for body in bodies}
    assert {("CMD", 1), ("CMD", 2), ("ARGS", 1), ("ARGS", 2), ("RANGE", 2)} <= shapes


def test_servo_pulses_follow_positions(harness):
    records = [f"0 {encode_set([150, 0, 90, 180, 45], 3).hex()}", "1000", "?", "1400", "?"]
    out = run_harness(harness, 0, records).splitlines()
    assert out[0].startswith("OK,S,3,150,5,90,170,45*")
    servo = dict(item.split(":") for item in out[1].split()[1:])
    model = FirmwareModel()
    model.feed(encode_set([150, 0, 90, 180, 45], 3), 0)
    model.update(1000)
    pins = ["3", "5", "6", "9", "10"]
    assert list(servo) == pins
    assert [int(servo[p]) for p in pins] == [1000 + a * 1000 // 180 for a in model.positions]
    # 1.4 s without a command: the watchdog relaxed the hand at the servo outputs too.
    servo = dict(item.split(":") for item in out[2].split()[1:])
    model.update(1400)
    assert model.relaxed
    assert [int(servo[p]) for p in pins] == [1000 + a * 1000 // 180 for a in model.positions]
