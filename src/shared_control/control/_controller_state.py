"""The file form of a :class:`~shared_control.control.SharedController` (its ``save`` / ``load``).

A controller folder is one :func:`shared_control.state.save_state` container of kind
``SharedController`` (version 2): the parameters (each parameter object by type name and
parameters), the profile, and the nested state of the fitted layers.
"""

from __future__ import annotations

from typing import Any

from shared_control import state
from shared_control.control._adl_trackers import ADLFilter, ADLHysteresis
from shared_control.control._consistency import check_controller
from shared_control.control._layers import FittedLayers
from shared_control.control._params import electrodes
from shared_control.control._policy import ActuationPolicy
from shared_control.control._rest import RestWatch
from shared_control.control._segment_tracker import SegmentTracker
from shared_control.control._sensors import SensorCheck
from shared_control.control._trackers import FrameTracker
from shared_control.data import Profile
from shared_control.errors import ModelFormatError, ProfileError

__all__ = ["FIT_ONLY", "PARTS", "REMOVED", "load_controller", "save_controller"]

#: The parameter objects of the controller (saved by type name and parameters).
PARTS = ("adl_tracker", "subtask_tracker", "sensor_check", "actuation_policy", "rest_watch")
#: Parts that files saved before them lack (they load at the default; see each part).
_NEWER_PARTS = ("rest_watch",)

#: Options that earlier versions saved and this one no longer has, each with the value it now
#: always has: a file saved with that value loads as fitted; any other value is refused (the
#: controller would no longer decide as it was saved to).
REMOVED = {
    "SharedController": {"subtask_window_frames": None, "first_subtask": True},
    "FrameTracker": {"evidence_weight": 1.0, "indicator_weight": None, "durations": "gamma",
                     "habit_kappa": None, "boundary_weight": 0.0, "floor": 0.01,
                     "min_spread": 0.3},
    "ADLFilter": {"exponent": 1.0, "change_confidence": 0.999},
    "ActuationPolicy": {"dwell_frames": 1, "hold_through_touch": False, "warmup": "prior"},
    "SensorCheck": {"emg_tolerance": 0.0, "acc_limit_g": 8.0},
}

#: Options of earlier versions that only shaped the fit: what they chose is in the layers.
FIT_ONLY = ("recall_variant", "acc_adl_kernels", "emg_subtask_frames", "subtask_cv")


def _drop_removed(kind: str, params: dict, where: str, same: dict | None = None) -> dict:
    """``params`` without the removed options of ``kind`` (ModelFormatError for one that
    was set to do something); ``same`` maps an option to a second value meaning "nothing"."""
    out = dict(params)
    for name, off in REMOVED.get(kind, {}).items():
        if name in out:
            value = out.pop(name)
            if value != off and (same is None or value != same.get(name)):
                raise ModelFormatError(
                    f"{where}: saved with {kind}({name}={value!r}), an option this version "
                    "no longer has; refit the model")
    return out


def save_controller(ctrl: Any, directory, *, force: bool = False,
                    provenance: dict | None = None) -> None:
    """Write a fitted controller (see ``SharedController.save``; it checks the fit)."""
    if not hasattr(ctrl.layers_, "to_state"):
        raise TypeError("these layers cannot be saved (not made by fit_layers)")
    params = ctrl.get_params(deep=False)
    params.pop("profile")
    if not (params["random_state"] is None or isinstance(params["random_state"], int)):
        params["random_state"] = None  # a Generator cannot be stored; the fit is done
    idx = electrodes(params["electrodes"])  # a range or an array, stored as a list
    params["electrodes"] = None if idx is None else list(idx)
    for name in PARTS:
        part = getattr(ctrl, f"{name}_")
        params[name] = {"type": type(part).__name__, "params": part.get_params()}
    layer_meta, arrays = ctrl.layers_.to_state()
    meta = {"type": "SharedController", "version": 2, "params": params,
            "profile": ctrl.profile.to_dict(), "layers": layer_meta}
    state.save_state(directory, meta, arrays, kind="SharedController", force=force,
                     provenance=provenance)


def load_controller(cls: type, directory) -> Any:
    """Read a controller folder into ``cls`` (see ``SharedController.load``)."""
    meta, arrays = state.load_state(directory, kind="SharedController")
    where = f"{directory}: controller"
    state.check_type(meta, "SharedController", (2,))
    try:
        profile = Profile.from_dict(meta["profile"])
    except ProfileError as exc:
        raise ModelFormatError(f"{where}: bad profile: {exc}") from None
    except (KeyError, TypeError) as exc:
        raise ModelFormatError(f"{where}: missing {exc}") from None
    params = state.check_field(meta, "params", dict)
    parts = {c.__name__: c for c in (ADLFilter, ADLHysteresis, FrameTracker, SegmentTracker,
                                      SensorCheck, ActuationPolicy, RestWatch)}
    params = _drop_removed("SharedController", params, where,
                           {"subtask_window_frames": params.get("window_frames")})
    for name in FIT_ONLY:
        params.pop(name, None)
    # Earlier versions took the frame rate as a parameter; the layers hold it now.
    rate = params.pop("frame_rate_hz", None)
    # Earlier versions kept the onset windows in the controller (files written before them
    # were fitted without): they belong to the frame tracker now.
    onset = params.pop("subtask_onset_frames", 0)
    spec = params.get("subtask_tracker")
    if isinstance(spec, dict) and spec.get("type") == "FrameTracker" and isinstance(
            spec.get("params"), dict) and "onset_frames" not in spec["params"]:
        spec = params["subtask_tracker"] = {**spec, "params": {**spec["params"],
                                                               "onset_frames": onset}}
    try:
        for name in PARTS:
            spec = params.get(name)
            if spec is None and name in _NEWER_PARTS:
                continue
            if not isinstance(spec, dict) or spec.get("type") not in parts or not isinstance(
                    spec.get("params"), dict):
                raise ModelFormatError(f"{where}: params.{name} is malformed")
            kept = _drop_removed(spec["type"], spec["params"], where)
            params[name] = parts[spec["type"]](**kept)
        layer_meta = dict(state.check_field(meta, "layers", dict))
        if rate is not None and "frame_rate_hz" not in layer_meta:
            layer_meta["frame_rate_hz"] = rate
        layers = FittedLayers.from_state(profile, layer_meta, arrays)
        ctrl = cls.from_layers(profile, layers, **params)
        check_controller(ctrl, where)
        ctrl.warm_up()
    except ModelFormatError:
        raise
    except (TypeError, ValueError) as exc:
        raise ModelFormatError(f"{where}: bad parameters: {exc}") from None
    return ctrl
