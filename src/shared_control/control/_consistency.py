"""Cross-checks of a loaded controller: the parts agree with each other, so a session steps.

Each estimator's ``from_state`` checks its own fields; a saved controller can still combine
parts that are each valid and disagree (a sub-task classifier of 4 axes fed 3-axis frames, a
window of 99 frames for kernels fitted on 100, a recall whose sub-tasks are not the
profile's). Such a model would load and then raise inside ``ControllerSession.step``. These
checks run on the load path and refuse it with a :class:`ModelFormatError` naming the field:

- :func:`check_layers` (from ``FittedLayers.from_state``): every accelerometer classifier reads
  3 axes and fits its window (``8 * max(dilation) + 1`` frames at most), and the recall's
  vocabulary is the profile's for every fitted ADL;
- :func:`check_controller` (from ``SharedController.load``): the controller's windows hold
  every layer's window.
"""

from __future__ import annotations

from typing import Any

from shared_control.data import FORCE_STATES
from shared_control.errors import ModelFormatError

__all__ = ["ACC_AXES", "check_controller", "check_layers"]

#: Axes of the accelerometer frames a session feeds the classifiers (``step(acc_frame)``).
ACC_AXES = 3


def _classifiers(layers: Any, keys: dict[str, dict[str, str]]):
    """``(field, model, window, window field)`` of every accelerometer classifier."""
    rec_window = int(layers.adl_recognizer.window_frames)
    for adl in layers.adls:
        m = layers.per_adl[adl]
        yield (keys["subtask"][adl], m.subtask, layers.subtask_window_frames,
               "subtask_window_frames")
        if m.recent is not None:
            yield (keys["recent"][adl], m.recent, layers.recent_window_frames,
                   "recent_window_frames")
    if layers.acc_adl_model is not None:
        yield "acc_adl", layers.acc_adl_model, rec_window, "adl/params/window_frames"


def check_layers(layers: Any, profile: Any, keys: dict[str, dict[str, str]]) -> None:
    """Refuse fitted layers whose parts disagree (see the module docstring).

    Parameters
    ----------
    layers : FittedLayers
        Just rebuilt from a state.
    profile : Profile
        The profile saved with them.
    keys : dict
        ``{"subtask": {adl: prefix}, "recent": {adl: prefix}}``: where each ADL's classifiers
        are nested in the state (for the messages).

    Raises
    ------
    ModelFormatError
        Naming the field at fault.
    """
    for key, model, window, wfield in _classifiers(layers, keys):
        if int(model.n_axes) != ACC_AXES:
            raise ModelFormatError(f"state field '{key}/n_axes': {model.n_axes}, the "
                                   f"accelerometer frames have {ACC_AXES} axes")
        if window is None or int(model.min_frames) > int(window):
            raise ModelFormatError(f"array '{key}/dilations': the kernels need windows of "
                                   f"{model.min_frames} frames or more, state field "
                                   f"'{wfield}' is {window}")
    _check_recall(layers.recall_model, profile, layers.adls)


def _check_recall(rr: Any, profile: Any, adls) -> None:
    """The recall holds the profile's table (sub-tasks, force independence, actuations) for
    every fitted ADL, and the profile's safe actuation."""
    if rr.safe_actuation_ != profile.safe_actuation:
        raise ModelFormatError(f"state field 'recall/safe_actuation': {rr.safe_actuation_!r}, "
                               f"the profile's is {profile.safe_actuation!r}")
    rows = {key: i for i, key in enumerate(rr.subtasks_)}
    for adl in adls:
        for sub in profile.subtasks(adl):
            i = rows.get((adl, sub))
            if i is None:
                raise ModelFormatError(f"state field 'recall/subtasks': no entry for sub-task "
                                       f"{sub!r} of ADL {adl!r} of the profile")
            want = [profile.actuation(adl, sub, fs) for fs in FORCE_STATES]
            got = [rr.actuations_[k] for k in rr.table_[i]]
            if got != want or bool(rr.force_independent_[i]) != bool(
                    profile.is_force_independent(adl, sub)):
                raise ModelFormatError(f"state field 'recall/subtasks/{i}': sub-task {sub!r} of "
                                       f"ADL {adl!r} differs from the profile's (actuations "
                                       f"{got}, the profile {want})")


def check_controller(ctrl: Any, where: str) -> None:
    """Refuse a loaded controller whose windows do not hold its layers' windows.

    A session keeps ``window_frames`` frames of each stream and queries every layer from
    them, so each layer's window must fit in it: the sub-task classifiers'
    (``subtask_window_frames``), the recent-motion classifiers', the accelerometer ADL
    classifier's (the ADL recognizer's window), the EMG sub-task model's frames and the EMG
    encoder's n-grams.

    Parameters
    ----------
    ctrl : SharedController
        Built by the load from a state with :class:`FittedLayers`.
    where : str
        The folder, for the messages.

    Raises
    ------
    ModelFormatError
        Naming the parameter and the layer field.
    """
    layers = ctrl.layers_
    w = int(ctrl.window_frames)
    needs = [("layers/subtask_window_frames", layers.subtask_window_frames),
             ("layers/adl/params/window_frames", layers.adl_recognizer.window_frames),
             ("layers/recent_window_frames", layers.recent_window_frames),
             ("layers/emg_subtask/frames", layers.emg_subtask_frames()),
             ("layers/adl/params/ngram or indicator_ngram", layers.min_emg_frames)]
    for name, need in needs:
        if need is not None and int(need) > w:
            raise ModelFormatError(f"{where}: state field 'params/window_frames' is {w} frames, "
                                   f"shorter than '{name}' ({need}); the windows would never "
                                   "fill")
