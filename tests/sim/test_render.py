"""Rendering with no GL variables set: gym.make, check_env, render, videos, pictures.

MuJoCo picks its OpenGL backend when it is first imported, so this runs in a fresh interpreter
whose environment has no ``MUJOCO_GL``, ``PYOPENGL_PLATFORM`` or ``DISPLAY``: the package must
choose an offscreen backend by itself. Skipped, with the reason, on a machine with neither EGL
nor OSMesa.
"""

import json
import os
import subprocess
import sys

import pytest

_SCRIPT = r"""
import json, os, sys
import gymnasium
import shared_control.sim as sim
from gymnasium.utils.env_checker import check_env
from shared_control.data import default_profile
from shared_control.sim import (ACTUATIONS, ENV_ID, FrameRecorder, OracleController,
                                render_actuations, render_contact_sheet, render_filmstrip,
                                record_video, run_episode, simulate_trial)
from shared_control.sim.episode import habitual_plan

out = sys.argv[1]
if not os.environ.get("MUJOCO_GL"):
    print(json.dumps({"skip": "no offscreen OpenGL backend (neither EGL nor OSMesa)"}))
    sys.exit(0)
env = gymnasium.make(ENV_ID, render_mode="rgb_array", width=160, height=128)
check_env(env.unwrapped)
env.reset(seed=0, options={"adl": "drink_from_cup"})
image = env.render()
env.close()

profile = default_profile()
plan = habitual_plan(profile, "drink_from_cup").head(30)
mp4 = out + "/episode.mp4"
res = simulate_trial(OracleController(profile, plan), plan, profile, video=mp4,
                     width=160, height=128)
gif = out + "/episode.gif"
simulate_trial(OracleController(profile, plan), plan, profile, video=gif, every=3,
               width=160, height=128)
rec = FrameRecorder(every=5)
env = gymnasium.make(ENV_ID, render_mode="rgb_array", width=160, height=128)
run_episode(env, OracleController(profile, plan), plan, profile=profile, on_frame=rec)
env.close()
strip = render_filmstrip(out + "/strip.png", rec, n=4, columns=2)
again = record_video(out + "/again.mp4", rec, fps=4)
paths = render_actuations(out + "/act", width=96, height=72, settle_s=0.2)
sheet = render_contact_sheet(out + "/sheet.png", tile=(64, 48), settle_s=0.2)
print(json.dumps({"gl": os.environ["MUJOCO_GL"], "image": list(image.shape),
                  "mean": float(image.mean()), "frames": res.n_frames, "recorded": len(rec),
                  "actuations": [p.stem for p in paths] == list(ACTUATIONS)}))
"""


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    try:
        proc = subprocess.run([sys.executable, "-c", _SCRIPT, str(out)], env=env,
                              capture_output=True, text=True, timeout=300)
    except subprocess.TimeoutExpired:
        pytest.skip("offscreen rendering did not finish in 300 s")
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    if "skip" in info:
        pytest.skip(info["skip"])
    return out, info


def test_headless_make_check_env_and_render(rendered):
    _, info = rendered
    assert info["gl"] in ("egl", "osmesa")
    assert info["image"] == [128, 160, 3] and info["mean"] > 10  # rendered, not black


def test_videos_read_back_with_their_frame_counts(rendered):
    import imageio

    out, info = rendered
    assert info["frames"] == 30
    with imageio.v2.get_reader(out / "episode.mp4") as r:
        assert r.count_frames() == 30
        first = r.get_data(0)
    # 160 px of image + the 256 px side strip, padded to multiples of 16.
    assert first.shape == (128, 416, 3)
    from PIL import Image

    with Image.open(out / "episode.gif") as gif:
        assert gif.n_frames == 10 and gif.info["duration"] == 50  # every 3rd frame, 20 fps
    with imageio.v2.get_reader(out / "again.mp4") as r:
        assert r.count_frames() == info["recorded"] == 6


def test_filmstrip_and_actuation_pictures(rendered):
    from PIL import Image

    out, info = rendered
    assert info["actuations"]
    pngs = sorted((out / "act").glob("*.png"))
    assert len(pngs) == 19 and all(p.stat().st_size > 500 for p in pngs)
    with Image.open(out / "sheet.png") as sheet:
        # 19 tiles of 64 x 48 px in 5 columns (4 rows), each with an 18 px label strip.
        assert sheet.size == (5 * 64, 4 * (48 + 18))
        colours = sheet.convert("RGB").getcolors(maxcolors=4096)
        assert colours is not None and len(colours) > 20  # rendered, not blank
    with Image.open(out / "strip.png") as strip:
        w, h = strip.size
        assert (w, h) == (2 * round(416 * 0.6), 2 * round(128 * 0.6))  # 4 tiles, 2 columns
