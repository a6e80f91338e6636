"""``--view``: the live session in the rerun viewer (optional extra ``view``: rerun-sdk).

What is sent, on the timeline ``time`` (seconds on the frame grid) and ``frame``:

- ``emg/group_k``: the mean MAV envelope of each group of 8 EMG channels;
- ``acc/x|y|z``: the accelerometer frame, g;
- ``confidence/adl|subtask|intent|recall``: the per-layer confidences;
- ``safe``: 1 for a safe decision;
- ``force_state``, ``adl``, ``subtask``, ``actuation``: text entries, one each time the value
  changes (with the confidence, and the reason of a safe decision);
- ``truth/adl_subtask``: the label of the frame, when a truth stream is read (``--truth``);
- ``hand``: a picture of the simulated hand every ``image_every`` frames (``--hand sim``).

Numbers are buffered and sent as columns (``rerun.send_columns``) every ``chunk_frames``
frames, not one call per sample. The layout is sent first (:func:`layout`): the EMG envelopes,
the accelerometer, the confidences and the safe flag as time series on the left; the text
timelines (ADL, sub-task, actuation, force state, truth) and the hand on the right.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from shared_control.errors import SharedControlError

__all__ = ["LiveView", "check_rerun"]

GROUP = 8  # EMG channels per envelope line


def layout() -> Any:
    """The viewer's layout of a live session (a rerun blueprint)."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/emg", name="EMG envelope, mV (groups of 8)"),
                rrb.TimeSeriesView(origin="/acc", name="accelerometer, g"),
                rrb.TimeSeriesView(origin="/confidence", name="confidence per layer"),
                rrb.TimeSeriesView(origin="/safe", name="safe decision"),
            ),
            rrb.Vertical(
                rrb.TextLogView(origin="/", name="ADL, sub-task, actuation, force, truth"),
                rrb.Spatial2DView(origin="/hand", name="hand"),
            ),
            column_shares=[2, 1],
        ),
        collapse_panels=True,
    )


def check_rerun() -> None:
    """Raise a clear error when rerun-sdk is not installed."""
    try:
        import rerun  # noqa: F401
    except ImportError as exc:
        raise SharedControlError(f"--view needs rerun-sdk ({exc}): pip install "
                                 f"'shared-control[view]'") from None


class LiveView:
    """Sends a live session to rerun.

    Parameters
    ----------
    controller : SharedController
        For the frame rate and the channel count.
    save : Path, optional
        Write an ``.rrd`` file instead of opening (spawning) the viewer.
    hand : object, optional
        The hand; its ``image()`` is shown when it has one.
    chunk_frames : int
        Frames per column batch.
    image_every : int
        Frames between pictures of the hand.
    """

    def __init__(self, controller: Any, save: Path | None = None, hand: Any = None,
                 chunk_frames: int = 10, image_every: int = 10) -> None:
        import rerun as rr

        self.rr = rr
        rr.init("shared-control-live", spawn=False)
        if save is not None:
            rr.save(str(save))
        else:
            # the viewer ships with rerun-sdk beside this Python, which need not be on PATH
            beside = Path(sys.executable).with_name("rerun")
            try:
                if beside.is_file():
                    rr.spawn(executable_path=str(beside))
                else:
                    rr.spawn()
            except Exception as exc:
                raise SharedControlError(f"--view: could not start the rerun viewer "
                                         f"({str(exc).splitlines()[0]}); write the view to a "
                                         f"file with --view-save FILE.rrd") from None
        rr.send_blueprint(layout())
        self.n_groups = max(1, -(-int(controller.n_emg_channels_) // GROUP))
        self.hand = hand if hasattr(hand, "image") else None
        self.chunk, self.image_every = max(1, int(chunk_frames)), max(1, int(image_every))
        self._rows: list[tuple[int, float, np.ndarray]] = []
        self._last_text: dict[str, str] = {}

    def frame(self, fr: Any, d: Any, force_state: str, truth: str | None = None) -> None:
        """Add one stepped frame, its decision and its label (when known)."""
        emg = np.asarray(fr.emg, dtype=np.float64)
        pad = np.full(self.n_groups * GROUP, np.nan)
        pad[:emg.size] = emg
        groups = np.nanmean(pad.reshape(self.n_groups, GROUP), axis=1)
        row = np.concatenate([groups, np.asarray(fr.acc, dtype=np.float64)[:3],
                              [d.adl_confidence, d.subtask_confidence, d.intent_confidence,
                               d.recall_confidence, float(d.safe)]])
        t = float(d.timestamp_s or 0.0)
        self._rows.append((int(fr.index), t, row))
        texts = {"force_state": force_state,
                 "adl": f"{d.adl} ({d.adl_confidence:.2f})" if d.adl else "-",
                 "subtask": f"{d.subtask} ({d.intent_confidence:.2f})" if d.subtask else "-",
                 "actuation": d.actuation + (f" SAFE {d.reason}" if d.safe else "")}
        if truth is not None:
            texts["truth/adl_subtask"] = truth
        changed = {k: v for k, v in texts.items()
                   if self._last_text.get(k, "").split(" (")[0] != v.split(" (")[0]}
        if changed:
            rr = self.rr
            rr.set_time("frame", sequence=int(fr.index))
            rr.set_time("time", duration=t)
            for k, v in changed.items():
                rr.log(k, rr.TextLog(v))
            self._last_text.update(changed)
        if self.hand is not None and fr.index % self.image_every == 0:
            rr = self.rr
            rr.set_time("frame", sequence=int(fr.index))
            rr.set_time("time", duration=t)
            rr.log("hand", rr.Image(self.hand.image()))
        if len(self._rows) >= self.chunk:
            self.flush()

    def flush(self) -> None:
        """Send the buffered numbers as columns."""
        if not self._rows:
            return
        rr = self.rr
        frames = np.array([r[0] for r in self._rows])
        times = np.array([r[1] for r in self._rows])
        x = np.vstack([r[2] for r in self._rows])
        self._rows.clear()
        idx = [rr.TimeColumn("frame", sequence=frames), rr.TimeColumn("time", duration=times)]
        names = ([f"emg/group_{g}" for g in range(self.n_groups)]
                 + ["acc/x", "acc/y", "acc/z", "confidence/adl", "confidence/subtask",
                    "confidence/intent", "confidence/recall", "safe"])
        for j, name in enumerate(names):
            rr.send_columns(name, indexes=idx, columns=rr.Scalars.columns(scalars=x[:, j]))

    def close(self) -> None:
        """Send what is buffered and end the recording stream."""
        self.flush()
        try:
            self.rr.disconnect()
        except Exception:
            pass
