"""Videos of closed-loop episodes: the hand, with what it should do beside what it did.

* :func:`simulate_trial` plays one trial in closed loop and, given ``video=``, writes it as an
  MP4 (H.264, through ``imageio`` and its ``imageio-ffmpeg`` plugin) or a GIF.
* :class:`VideoRecorder` is the per-frame callback that streams frames to a video file while an
  episode runs (``run_episode(..., on_frame=recorder)``); :class:`FrameRecorder` keeps them in
  memory instead (for a filmstrip, :func:`shared_control.sim.pictures.render_filmstrip`).
* :func:`record_video` writes frames already made, or a :class:`FrameRecorder`, to a file.

Each frame gets a side strip (``overlay=True``) with the time, the ADL, the true and the
predicted sub-task, the force state, the true actuation beside the one driven (green when they
agree, red when not), the fail-safe reasons and whether the object is held up.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import gymnasium
import imageio
import imageio_ffmpeg  # noqa: F401  (the plugin that ships the ffmpeg binary, for MP4)
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from shared_control._numbers import check_number
from shared_control.sim._env import ENV_ID
from shared_control.sim.episode import run_episode

__all__ = [
    "STRIP_WIDTH",
    "FrameRecorder",
    "VideoRecorder",
    "caption",
    "compose",
    "record_video",
    "simulate_trial",
]

#: Width of the side strip (pixels).
STRIP_WIDTH = 256
_BG, _FG, _DIM = (24, 26, 30), (235, 235, 235), (150, 155, 160)
_GOOD, _BAD, _WARN = (110, 210, 120), (240, 110, 100), (240, 190, 90)


def caption(frame_index: int, env, decision, truth) -> dict[str, Any]:
    """The text of a frame's side strip, from the arguments of an ``on_frame`` callback."""
    return {
        "frame": int(frame_index),
        "time_s": float(env.time_s),
        "adl": truth.adl,
        "subtask": truth.subtask,
        "pred_subtask": decision.subtask,
        "pred_adl": decision.adl,
        "force_state": truth.force_state,
        "truth": truth.actuation,
        "actuation": decision.actuation,
        "safe": "+".join(decision.reasons),
        "fault": decision.fault,
        "carried": truth.carried,
        "height_cm": 100.0 * float(env.object_height_m),
        "in_hand": bool(env.object_in_hand),
    }


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has no sized default font
        return ImageFont.load_default()


def compose(image: np.ndarray, text: dict[str, Any] | None, strip_width: int = STRIP_WIDTH
            ) -> np.ndarray:
    """``image`` with the side strip of ``text`` (see :func:`caption`) on its right.

    The result is padded to a multiple of 16 pixels in both directions (what H.264 encoders
    want). Without ``text``, only the padding is applied.
    """
    img = np.asarray(image, dtype=np.uint8)
    h, w = img.shape[:2]
    sw = int(strip_width) if text is not None else 0
    out_w, out_h = -(-(w + sw) // 16) * 16, -(-h // 16) * 16
    canvas = Image.new("RGB", (out_w, out_h), _BG)
    canvas.paste(Image.fromarray(img[..., :3]), (0, 0))
    if text is not None:
        draw = ImageDraw.Draw(canvas)
        big, small = _font(14), _font(12)
        x, y = w + 10, 8

        def line(label: str, value: str, color=_FG, font=small) -> None:
            nonlocal y
            draw.text((x, y), label, fill=_DIM, font=small)
            draw.text((x + 70, y), value, fill=color, font=font)
            y += 18

        draw.text((x, y), f"t = {text['time_s']:6.2f} s   frame {text['frame']}", fill=_FG,
                  font=big)
        y += 24
        line("ADL", str(text["adl"]).replace("_", " "))
        if text.get("pred_adl") and text["pred_adl"] != text["adl"]:
            line("  pred", str(text["pred_adl"]).replace("_", " "), _BAD)
        y += 4
        line("sub-task", "")
        line("  true", str(text["subtask"]))
        pred = text.get("pred_subtask")
        line("  pred", "-" if pred is None else str(pred),
             _DIM if pred is None else (_GOOD if pred == text["subtask"] else _BAD))
        y += 4
        line("force", str(text["force_state"]).replace("_", " "))
        y += 4
        line("actuation", "")
        line("  true", str(text["truth"]))
        ok = text["truth"] == text["actuation"]
        line("  hand", str(text["actuation"]), _GOOD if ok else _BAD, big)
        if text.get("fault"):
            line("  fault", str(text["fault"])[:24], _BAD)
        elif text.get("safe"):
            line("  safe", str(text["safe"])[:24], _WARN)
        y += 4
        held = "in hand" if text.get("in_hand") else "free"
        line("object", f"{text['height_cm']:5.1f} cm, {held}")
        if text.get("carried"):
            line("", "carried (profile)", _DIM)
    return np.asarray(canvas)


class FrameRecorder:
    """An ``on_frame`` callback that keeps rendered frames and their captions in memory.

    Parameters
    ----------
    camera : str, optional
        Camera name (default the environment's).
    every : int
        Keep one frame in ``every`` (1: all 20 per second).
    max_frames : int, optional
        Stop keeping frames after this many (memory: about 0.5 MB per 480 x 352 frame).
    """

    def __init__(self, camera: str | None = None, every: int = 1,
                 max_frames: int | None = None) -> None:
        every = check_number(every, "every", low=1, integer=True)
        self.camera, self.every, self.max_frames = camera, every, max_frames
        self.images: list[np.ndarray] = []
        self.captions: list[dict[str, Any]] = []

    def __call__(self, frame_index: int, env, decision, truth) -> None:
        if frame_index % self.every:
            return
        if self.max_frames is not None and len(self.images) >= self.max_frames:
            return
        self.images.append(env.render_image(self.camera))
        self.captions.append(caption(frame_index, env, decision, truth))

    def __len__(self) -> int:
        return len(self.images)


def _writer(path: Path, fps: float):
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return imageio.v2.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)
    if suffix not in (".mp4", ".m4v", ".mov", ".mkv"):
        raise ValueError(f"video path must end in .mp4 or .gif, got {path.name!r}")
    return imageio.v2.get_writer(path, fps=fps, codec="libx264", quality=7,
                                 macro_block_size=16, pixelformat="yuv420p")


class VideoRecorder:
    """An ``on_frame`` callback that streams frames to an MP4 or GIF file as the episode runs.

    Use it as a context manager (or call :meth:`close`)::

        with VideoRecorder("episode.mp4") as rec:
            result = run_episode(env, controller, trial, profile=profile, on_frame=rec)

    Parameters
    ----------
    path : str or Path
        ``.mp4`` (H.264, needs ``imageio-ffmpeg``) or ``.gif``.
    fps : float
        Frames per second of the file; 20 with ``every=1`` is real time (50 ms frames).
    overlay : bool
        Add the side strip of :func:`compose`.
    camera : str, optional
        Camera name (default the environment's).
    every : int
        Write one controller frame in ``every``.
    """

    def __init__(self, path: str | Path, *, fps: float = 20.0, overlay: bool = True,
                 camera: str | None = None, every: int = 1) -> None:
        fps = check_number(fps, "fps", low=0.0, low_open=True)
        every = check_number(every, "every", low=1, integer=True)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.overlay, self.camera, self.every = bool(overlay), camera, every
        self._writer = _writer(self.path, fps)
        self.n_frames = 0

    def add(self, image: np.ndarray, text: dict[str, Any] | None = None) -> None:
        """Append one frame (with its caption when ``overlay``)."""
        self._writer.append_data(compose(image, text if self.overlay else None))
        self.n_frames += 1

    def __call__(self, frame_index: int, env, decision, truth) -> None:
        if frame_index % self.every == 0:
            self.add(env.render_image(self.camera), caption(frame_index, env, decision, truth))

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def record_video(path: str | Path, frames_or_episode: FrameRecorder | Iterable, fps: float = 20.0,
                 overlay: bool = True) -> Path:
    """Write frames to an MP4 or GIF file.

    Parameters
    ----------
    path : str or Path
        ``.mp4`` (H.264 through imageio-ffmpeg) or ``.gif``.
    frames_or_episode : FrameRecorder or iterable
        A :class:`FrameRecorder` filled by an episode (its captions make the side strip), or
        an iterable of RGB images (H, W, 3) uint8, or of ``(image, caption)`` pairs.
    fps : float
        Frames per second.
    overlay : bool
        Draw the side strip when captions are available.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        For another file type, or no frames.
    """
    if isinstance(frames_or_episode, FrameRecorder):
        items: Iterable = zip(frames_or_episode.images, frames_or_episode.captions, strict=True)
    else:
        items = frames_or_episode
    rec = VideoRecorder(path, fps=fps, overlay=overlay)
    try:
        for item in items:
            if isinstance(item, tuple):
                rec.add(item[0], item[1])
            else:
                rec.add(item, None)
    finally:
        rec.close()
    if rec.n_frames == 0:
        rec.path.unlink(missing_ok=True)
        raise ValueError("record_video: no frames to write")
    return rec.path


def simulate_trial(controller, trial, profile, *, video: str | Path | None = None,
                   seed: int | None = 0, camera: str = "grasp", fps: float = 20.0,
                   every: int = 1, width: int = 480, height: int = 352,
                   on_frame=None, max_frames: int | None = None):
    """Play one trial in closed loop on ``gymnasium.make(ENV_ID)``, optionally filmed.

    Parameters
    ----------
    controller : object
        ``step(emg_frame, acc_frame, force_state) -> decision`` with ``.actuation`` (a fitted
        ``SharedController``, or ``OracleController(profile, trial)``).
    trial : Trial or EpisodePlan
        What is played (the true sub-tasks move the user's arm).
    profile : Profile
    video : str or Path, optional
        Write the episode to this ``.mp4`` or ``.gif``, with the side strip.
    seed : int, optional
        Object placement seed.
    camera : str
        Camera of the video (see :data:`shared_control.sim.CAMERAS`).
    fps, every : float, int
        Frame rate of the file and subsampling of the controller frames (20 and 1: real time).
    width, height : int
        Rendered image size (pixels), before the strip.
    on_frame : callable, optional
        A further per-frame callback, called after the recorder.
    max_frames : int, optional
        Play only the first frames of the trial.

    Returns
    -------
    EpisodeResult
    """
    env = gymnasium.make(ENV_ID, render_mode="rgb_array" if video else None, width=width,
                         height=height, camera=camera)
    recorder = VideoRecorder(video, fps=fps, camera=camera, every=every) if video else None

    def hook(i, loop, decision, truth):
        if recorder is not None:
            recorder(i, loop, decision, truth)
        if on_frame is not None:
            on_frame(i, loop, decision, truth)

    try:
        return run_episode(env, controller, trial, profile=profile, seed=seed,
                           on_frame=hook if (recorder or on_frame) else None,
                           max_frames=max_frames)
    finally:
        if recorder is not None:
            recorder.close()
        env.close()
