"""The Cortex-M4 build of an export and its run on an emulated board (QEMU ``mps2-an386``).

:func:`write_vectors` writes frames as a C header for the on-device harness
(``c/arm/main.c``), :func:`cross_build` compiles the export with Debian's
``arm-none-eabi-gcc`` (Thumb-2, hard float) and reports the sizes, :func:`run_qemu` runs it
with semihosting for the output and ``-icount shift=0`` (one nanosecond of virtual time per
instruction, read with SysTick), and :func:`parse_run` reads what the harness printed.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["ARM_FLAGS", "CrossBuild", "QemuRun", "cross_build", "cross_tools", "parse_run",
           "run_qemu", "write_vectors"]

#: Cortex-M4F: Thumb-2, the single-precision FPU, hard-float calling convention.
ARM_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16",
             "-ffp-contract=off", "-ffunction-sections", "-fdata-sections")
_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")


def cross_tools() -> str | None:
    """None when the cross compiler and QEMU are on PATH, else what is missing."""
    missing = [t for t in _TOOLS if shutil.which(t) is None]
    return None if not missing else "missing " + ", ".join(missing)


def write_vectors(path, emg: np.ndarray, acc: np.ndarray, force: np.ndarray) -> None:
    """Write frames ``emg (n, n_channels)``, ``acc (n, 3)`` and force-state indices ``(n,)``
    as ``vectors.h`` (doubles as exact hexadecimal literals)."""
    emg = np.asarray(emg, dtype=np.float64)
    acc = np.asarray(acc, dtype=np.float64)
    force = np.asarray(force, dtype=np.int64)
    n = emg.shape[0]
    if acc.shape != (n, 3) or force.shape != (n,) or n == 0:
        raise ValueError("emg, acc and force need the same number (> 0) of frames")

    def rows(a):
        return ",\n".join("    {" + ", ".join(float(v).hex() for v in r) + "}" for r in a)

    text = ["/* Generated: the equivalence vectors of the device harness. */",
            "#ifndef SC_VECTORS_H", "#define SC_VECTORS_H", f"#define SCV_N_FRAMES {n}",
            f"static const double scv_emg[{n}][{emg.shape[1]}] = {{\n{rows(emg)}\n}};",
            f"static const double scv_acc[{n}][3] = {{\n{rows(acc)}\n}};",
            f"static const int32_t scv_force[{n}] = {{"
            + ", ".join(str(int(v)) for v in force) + "};", "#endif", ""]
    Path(path).write_text("\n".join(text))


@dataclass
class CrossBuild:
    """A Cortex-M4 build: the ELF and the sizes ``arm-none-eabi-size`` reported.

    Attributes
    ----------
    elf : Path
    opt : str
        ``-Os`` or ``-O2``.
    library_text, library_data, library_bss : int
        Bytes of the library's own objects (``sc.o`` + ``sc_model.o``): code and constant
        tables (flash), initialised data, zeroed data.
    elf_text, elf_data, elf_bss : int
        The same for the whole harness image (with libm / libgcc and the test vectors).
    """

    elf: Path
    opt: str
    library_text: int
    library_data: int
    library_bss: int
    elf_text: int
    elf_data: int
    elf_bss: int

    @property
    def flash_bytes(self) -> int:
        """Flash the library needs: its code, tables and initialised data."""
        return self.library_text + self.library_data


def _size(paths) -> tuple[int, int, int]:
    res = subprocess.run(["arm-none-eabi-size", "-t", *map(str, paths)], capture_output=True,
                         text=True, check=True)
    total = res.stdout.strip().splitlines()[-1].split()
    return int(total[0]), int(total[1]), int(total[2])


def _run(cmd: list[str]) -> None:
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed:\n{res.stderr.strip()[-4000:]}")


def cross_build(export_dir, vectors_h, build_dir, opt: str = "-Os") -> CrossBuild:
    """Compile an export and the harness for the Cortex-M4 of ``mps2-an386``.

    Raises
    ------
    RuntimeError
        When the tools are missing or a step fails (with the tool's message).
    """
    if (why := cross_tools()) is not None:
        raise RuntimeError(why)
    if opt not in ("-Os", "-O2", "-O3", "-O1"):
        raise ValueError(f"opt must be -Os, -O1, -O2 or -O3, got {opt!r}")
    src = Path(export_dir)
    out = Path(build_dir)
    out.mkdir(parents=True, exist_ok=True)
    arm = resources.files("shared_control.device") / "c" / "arm"
    for name in ("main.c", "startup.c", "link.ld"):
        (out / name).write_text((arm / name).read_text())
    shutil.copyfile(vectors_h, out / "vectors.h")
    gcc = "arm-none-eabi-gcc"
    objs = []
    for name, std in (("sc.c", "-std=c99"), ("sc_model.c", "-std=c99")):
        o = out / (Path(name).stem + ".o")
        _run([gcc, *ARM_FLAGS, opt, std, "-pedantic", "-Wall", "-Wextra", "-Werror",
              "-I", str(src), "-c", str(src / name), "-o", str(o)])
        objs.append(o)
    for name in ("main.c", "startup.c"):
        o = out / (Path(name).stem + ".o")
        _run([gcc, *ARM_FLAGS, opt, "-std=gnu99", "-Wall", "-I", str(src), "-I", str(out),
              "-c", str(out / name), "-o", str(o)])
        objs.append(o)
    elf = out / f"sc{opt.replace('-', '_')}.elf"
    _run([gcc, *ARM_FLAGS, opt, "-nostartfiles", "-T", str(out / "link.ld"),
          "-Wl,--gc-sections", *map(str, objs), "-lm", "-lc", "-lgcc", "-o", str(elf)])
    lt, ld, lb = _size(objs[:2])
    et, ed, eb = _size([elf])
    return CrossBuild(elf=elf, opt=opt, library_text=lt, library_data=ld, library_bss=lb,
                      elf_text=et, elf_data=ed, elf_bss=eb)


@dataclass
class QemuRun:
    """What the harness printed on the emulated board.

    Attributes
    ----------
    decisions : (n, 11) int64
        Per frame: return code, ADL, sub-task, last sub-task, actuation, safe, reasons,
        resting, recalled actuation (the fields of ``sc_decision``), the work it ran (bits:
        1 ADL recognition, 2 change watch, 4 sub-task classification) and the SysTick ticks
        of ``sc_step``.
    insns_per_tick : float
        From the calibration loop of a known instruction count.
    full_decision_ticks : int
        Ticks of the harness's heaviest frame (every kernel once).
    state_bytes : int
        ``sizeof(sc_state)`` on the device.
    """

    decisions: np.ndarray
    insns_per_tick: float
    full_decision_ticks: int
    state_bytes: int

    @property
    def full_decision_insns(self) -> int:
        """Instructions of the heaviest frame."""
        return round(self.full_decision_ticks * self.insns_per_tick)

    def step_insns(self) -> np.ndarray:
        """Instructions of ``sc_step`` on every frame."""
        return np.round(self.decisions[:, 10] * self.insns_per_tick).astype(np.int64)


def run_qemu(elf, timeout_s: float = 300.0) -> str:
    """Run a harness ELF on QEMU's ``mps2-an386``; returns its semihosting output (the
    lines the harness printed).

    Raises
    ------
    RuntimeError
        When QEMU fails, times out or the program exits with a non-zero code.
    """
    cmd = ["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
           "-monitor", "none", "-serial", "none", "-icount", "shift=0",
           "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                             check=False)
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"qemu-system-arm did not finish in {timeout_s:g} s") from exc
    if res.returncode != 0:
        raise RuntimeError(f"qemu-system-arm exited with {res.returncode}:\n"
                           f"{(res.stderr or res.stdout).strip()[-2000:]}")
    # QEMU writes semihosting output to its standard error; keep both streams.
    return res.stdout + res.stderr


def parse_run(text: str) -> QemuRun:
    """Read the harness output of :func:`run_qemu`."""
    rows, cal, full, sb = [], None, None, None
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "frame":
            rows.append([int(v) for v in parts[2:13]])
        elif parts[0] == "calibration":
            cal = int(parts[1]) / max(int(parts[2]), 1)
        elif parts[0] == "full_decision":
            full = int(parts[1])
        elif parts[0] == "state_bytes":
            sb = int(parts[1])
    if cal is None or full is None or sb is None:
        raise RuntimeError(f"the harness output is incomplete:\n{text[-2000:]}")
    return QemuRun(decisions=np.array(rows, dtype=np.int64).reshape(-1, 11),
                   insns_per_tick=cal, full_decision_ticks=full, state_bytes=sb)
