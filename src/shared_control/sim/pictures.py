"""Still pictures of the simulated hand: the actuations, and filmstrips of an episode.

* :func:`render_contact_sheet`: the 19 actuations of the profile on one PNG
  (``docs/img/actuations.png``); :func:`render_actuations`: one PNG each.
* :func:`render_filmstrip`: a few frames of one episode in a row, each with its side strip, from
  a :class:`~shared_control.sim.video.FrameRecorder` (the report's view of a controller episode).

Rendering needs an OpenGL context; on a headless machine :mod:`shared_control.sim` picks EGL or
OSMesa by itself.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from shared_control._numbers import check_number
from shared_control.sim._env import ACTUATIONS, ShadowHandADLEnv
from shared_control.sim.video import FrameRecorder, compose

__all__ = ["render_actuations", "render_contact_sheet", "render_filmstrip"]
def _actuation_frames(env, settle_s: float):
    """Yield ``(name, env)`` with the hand (no object) in each actuation's posture."""
    steps = max(1, round(settle_s / env.control_dt_s))
    for name in ACTUATIONS:
        env.reset(seed=0, options={"object": "none"})
        if name in ("hold", "tighten_grip", "release"):
            env.actuate("power_grasp", n_steps=steps)
        env.actuate(name, n_steps=steps * (2 if name == "tighten_grip" else 1))
        yield name, env


def render_contact_sheet(
    path: str | Path,
    tile: tuple[int, int] = (256, 192),
    columns: int = 5,
    settle_s: float = 0.6,
    view: tuple[float, float] = (240.0, -20.0),
) -> Path:
    """Write one PNG with a labelled tile per actuation (19 tiles in a grid).

    Each tile shows the hand alone, from one camera (azimuth, elevation in degrees), after
    ``settle_s`` seconds of simulated time in the posture. Relative actuations (``hold``,
    ``tighten_grip``, ``release``) start from a power grasp. The image is quantised to 256
    colours so that the sheet stays small (about 200-300 KB at the default size).

    Needs an OpenGL backend for offscreen rendering (set ``MUJOCO_GL=egl`` or ``osmesa``
    before mujoco is first imported)::

        MUJOCO_GL=egl python -c "import shared_control.sim as s; \
            s.render_contact_sheet('docs/img/actuations.png')"

    Parameters
    ----------
    path : str or Path
        Output PNG (parent folders are created).
    tile : (int, int)
        Width and height of one tile, pixels.
    columns : int
        Tiles per row.
    settle_s : float
        Simulated seconds spent in each posture before the picture (s).
    view : (float, float)
        Camera azimuth and elevation, degrees.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    RuntimeError
        When no renderer can be created (no OpenGL backend).
    """
    width = check_number(tile[0], "tile width", low=32, integer=True)  # pixels
    height = check_number(tile[1], "tile height", low=32, integer=True)
    columns = check_number(columns, "columns", low=1, integer=True)
    label_h = 18
    rows = -(-len(ACTUATIONS) // columns)
    sheet = Image.new("RGB", (columns * width, rows * (height + label_h)), "white")
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=13)
    except TypeError:  # Pillow < 10.1 has no sized default font
        font = ImageFont.load_default()
    env = ShadowHandADLEnv(width=width, height=height)
    try:
        cam = mujoco.MjvCamera()
        cam.distance = 0.36
        cam.azimuth, cam.elevation = view
        for k, (name, e) in enumerate(_actuation_frames(env, settle_s)):
            cam.lookat[:] = e.data.xpos[e.scene.palm_body] + np.array([0.06, 0.03, 0.0])
            img = Image.fromarray(e.render_image(cam))
            x, y = (k % columns) * width, (k // columns) * (height + label_h)
            sheet.paste(img, (x, y + label_h))
            draw.text((x + 4, y + 2), f"{k + 1}. {name}", fill="black", font=font)
    finally:
        env.close()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
    return out


def render_actuations(
    out_dir: str | Path, width: int = 480, height: int = 360, settle_s: float = 0.6
) -> list[Path]:
    """Write one PNG per actuation (hand alone, two views side by side) to ``out_dir``.

    Needs an OpenGL backend for offscreen rendering (set ``MUJOCO_GL=egl`` or ``osmesa`` before
    importing mujoco). Relative actuations (``hold``, ``tighten_grip``, ``release``) start from
    a power grasp; the others from the open hand.

    Returns
    -------
    list of Path
        The files written, ``<out_dir>/<actuation>.png``.

    Raises
    ------
    RuntimeError
        When no renderer can be created (no OpenGL backend).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = ShadowHandADLEnv(width=width, height=height)
    written = []
    try:
        cam = mujoco.MjvCamera()
        cam.distance = 0.36
        for name, _ in _actuation_frames(env, settle_s):
            cam.lookat[:] = env.data.xpos[env.scene.palm_body] + np.array([0.06, 0.03, 0.0])
            views = []
            for az, el in ((90.0, -15.0), (200.0, -25.0)):
                cam.azimuth, cam.elevation = az, el
                views.append(env.render_image(cam))
            path = out / f"{name}.png"
            matplotlib.image.imsave(path, np.concatenate(views, axis=1))
            written.append(path)
    finally:
        env.close()
    return written


def render_filmstrip(path: str | Path, recording: FrameRecorder, n: int = 6,
                     columns: int = 3, frames: list[int] | None = None,
                     scale: float = 0.6) -> Path:
    """Write ``n`` frames of one episode as a PNG grid, each with its side strip.

    Parameters
    ----------
    path : str or Path
        Output PNG (parent folders are created).
    recording : FrameRecorder
        The frames of an episode (``run_episode(..., on_frame=recorder)``).
    n : int
        Frames shown, evenly spaced over the recording (ignored when ``frames`` is given).
    columns : int
        Tiles per row.
    frames : list of int, optional
        Indices into the recording to show instead.
    scale : float
        Size of each tile relative to the recorded frame with its strip.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        For an empty recording or bad sizes.
    """
    if len(recording) == 0:
        raise ValueError("render_filmstrip: the recording has no frames")
    n = check_number(n, "n", low=1, integer=True)
    columns = check_number(columns, "columns", low=1, integer=True)
    scale = check_number(scale, "scale", low=0.05, high=4.0)
    if frames is None:
        frames = sorted({int(x) for x in np.rint(np.linspace(0, len(recording) - 1, n))})
    tiles = []
    for j, index in enumerate(frames):  # frames of the recording
        k = check_number(index, f"frames[{j}]", low=0, high=len(recording) - 1, integer=True)
        tile = Image.fromarray(compose(recording.images[k], recording.captions[k]))
        tiles.append(tile.resize((max(1, round(tile.width * scale)),
                                  max(1, round(tile.height * scale))), Image.LANCZOS))
    w, h = tiles[0].size
    cols = min(columns, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = Image.new("RGB", (cols * w, rows * h), "white")
    for k, tile in enumerate(tiles):
        sheet.paste(tile, ((k % cols) * w, (k // cols) * h))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, optimize=True)
    return out
