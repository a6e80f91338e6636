"""Fixtures of the live tests: a saved tiny model, a short labelled trial, and a runner that puts
every test that opens an LSL stream in a network namespace of its own.

The namespace (``unshare -rn``) has only the loopback interface, brought up before anything
runs, and LSL reads ``lsl.cfg`` (``ResolveScope = machine``, IPv6 off): no packet can leave
the machine, whatever LSL tries. Where user namespaces are not allowed the LSL tests are
skipped with the reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SCENARIO = HERE / "_scenario.py"
N_FRAMES = 420  # frames of the short trial (21 s at 20 Hz)

LSL_CFG = "[ports]\nIPv6 = disable\n[multicast]\nResolveScope = machine\n"

# Bring lo up, refuse to run if the namespace has any other interface, then run the command.
_NETNS = ('ip link set lo up && [ "$(ip -o link | cut -d: -f2 | tr -d " ")" = "lo" ] || '
          '{ echo "network namespace has more than lo" >&2; exit 97; }; exec "$@"')


def _netns_reason() -> str | None:
    if sys.platform != "linux":
        return "network namespaces need Linux"
    for tool in ("unshare", "ip"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed"
    try:
        r = subprocess.run(["unshare", "-rn", "sh", "-c", _NETNS, "sh", "true"],
                           capture_output=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unshare -rn failed: {exc}"
    if r.returncode != 0:
        return ("user and network namespaces are not allowed here (unshare -rn: "
                f"{r.stderr.decode(errors='replace').strip() or r.returncode})")
    try:
        import pylsl  # noqa: F401
    except ImportError as exc:
        return f"pylsl is not installed ({exc})"
    return None


@pytest.fixture(scope="session")
def netns():
    """A function running ``argv`` in a fresh network namespace with only loopback up.

    ``netns(argv, cwd, timeout=...) -> subprocess.CompletedProcess`` (text output). Skips the
    test when namespaces are not allowed.
    """
    reason = _netns_reason()
    if reason is not None:
        pytest.skip(reason)

    def run(argv: list[str], cwd: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
        cfg = Path(cwd) / "lsl.cfg"
        cfg.write_text(LSL_CFG, encoding="utf-8")
        env = dict(os.environ, LSLAPICFG=str(cfg),
                   NUMBA_CACHE_DIR=os.environ.get("NUMBA_CACHE_DIR",
                                                  str(ROOT / ".numba-cache")),
                   PYTHONUNBUFFERED="1", MPLBACKEND="Agg")
        return subprocess.run(["unshare", "-rn", "sh", "-c", _NETNS, "sh", *argv], cwd=cwd,
                              env=env, capture_output=True, text=True, timeout=timeout)

    return run


@pytest.fixture(scope="session")
def live_files(tmp_path_factory, tiny_controller, tiny_twin):
    """``(model_dir, trial_file)``: the tiny controller saved, and a file holding the first
    :data:`N_FRAMES` frames of its held-out ``open_jar`` trial 2 (labelled)."""
    from shared_control.data import Dataset, Trial

    d = tmp_path_factory.mktemp("live")
    model = d / "model"
    tiny_controller.save(model)
    t = tiny_twin.select(adl="open_jar", trials=[2]).trials[0]
    n = N_FRAMES
    short = Trial(t.subject, t.adl, t.trial, t.emg[:n], t.acc[:n], t.subtask[:n],
                  t.segment[:n], t.force_state[:n], t.last_rep[:n], t.frame_rate_hz)
    path = d / "trial.h5"
    Dataset([short], meta={"source": "tiny twin, open_jar trial 2, first frames"}).save(path)
    return model, path


@pytest.fixture
def scenario(netns, live_files, tmp_path):
    """Run ``tests/live/_scenario.py NAME`` in a namespace; returns the completed process and
    the work folder (holding ``rec.h5``, ``rec.live.h5``, ``result.json``)."""
    model, trial = live_files

    def run(name: str, *extra: str, timeout: float = 120.0):
        p = netns([sys.executable, str(SCENARIO), name, str(model), str(trial), str(tmp_path),
                   *extra], cwd=tmp_path, timeout=timeout)
        return p, tmp_path

    return run
