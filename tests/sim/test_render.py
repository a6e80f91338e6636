"""Offscreen pictures of the actuations (skipped without an OpenGL backend).

MuJoCo picks its OpenGL backend when it is first imported, so the rendering runs in a fresh
interpreter with ``MUJOCO_GL=egl``.
"""

import os
import subprocess
import sys

import pytest

_SCRIPT = """
import sys
from shared_control.sim import (ACTUATIONS, ShadowHandADLEnv, render_actuations,
                                render_contact_sheet)
try:
    probe = ShadowHandADLEnv(width=64, height=48)
    probe.reset(seed=0)
    probe.render_image()
    probe.close()
except Exception as exc:
    print("NO-RENDERER", type(exc).__name__, exc)
    sys.exit(0)
paths = render_actuations(sys.argv[1], width=96, height=72, settle_s=0.2)
assert [p.stem for p in paths] == list(ACTUATIONS), paths
sheet = render_contact_sheet(sys.argv[1] + "/sheet/actuations.png", tile=(64, 48), settle_s=0.2)
print("OK", len(paths))
"""


def test_render_actuations(tmp_path):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    try:
        out = subprocess.run([sys.executable, "-c", _SCRIPT, str(tmp_path)], env=env,
                             capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.skip("offscreen rendering did not finish in 120 s")
    if out.returncode != 0 and ("GL" in out.stderr or "EGL" in out.stderr):
        pytest.skip(f"no offscreen OpenGL renderer: {out.stderr.strip().splitlines()[-1]}")
    assert out.returncode == 0, out.stderr
    if out.stdout.startswith("NO-RENDERER"):
        pytest.skip(f"no offscreen OpenGL renderer: {out.stdout.strip()}")
    assert out.stdout.strip().endswith("OK 19")
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(pngs) == 19 and all(p.stat().st_size > 500 for p in pngs)
    assert pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    with Image.open(tmp_path / "sheet" / "actuations.png") as sheet:
        # 19 tiles of 64 x 48 px in 5 columns (4 rows), each with an 18 px label strip.
        assert sheet.size == (5 * 64, 4 * (48 + 18))
        colours = sheet.convert("RGB").getcolors(maxcolors=4096)
        assert colours is not None and len(colours) > 20  # rendered, not blank
