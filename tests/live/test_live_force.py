"""The force-state estimator from fingertip pressure and its calibration file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shared_control.errors import DataFormatError
from shared_control.live import ForceStateEstimator, default_path, pressure_of


def test_states_from_level_and_rate_of_fall():
    est = ForceStateEstimator(touch_n=0.5, grip_n=4.0, slip_rate_n_s=10.0, frame_rate_hz=20.0)
    seq = [[0.0, 0.1], [1.0, 0.2], [5.0, 3.0], [5.1, 3.0], [4.0, 3.0], [3.9, 2.9], [0.1, 0.0]]
    # 5.1 -> 4.0 N in 50 ms is a fall of 22 N/s: slipping; 4.0 -> 3.9 is 2 N/s: touch
    assert [est(p) for p in seq] == ["no_contact", "touch", "gripping", "gripping", "slipping",
                                     "touch", "no_contact"]
    assert est([np.nan, 1.0]) == "invalid"


def test_the_pressure_that_stream_publishes_reads_back_as_its_force_states():
    states = np.array(["no_contact"] * 3 + ["touch"] * 3 + ["gripping"] * 4 + ["slipping"] * 3
                      + ["gripping"] * 2)
    est = ForceStateEstimator(touch_n=0.5, grip_n=4.0, slip_rate_n_s=10.0)
    got = [est(p) for p in pressure_of(states)]
    assert got == list(states)


def test_calibration_from_rest_and_grip_and_its_file(tmp_path):
    rng = np.random.default_rng(0)
    rest = np.abs(rng.normal(0.0, 0.02, (60, 5)))
    grip = rng.normal(8.0, 0.5, (60, 5))
    est = ForceStateEstimator.calibrate(rest, grip)
    assert rest.max() < est.touch_n < est.grip_n < grip.max()
    assert est(rest[0]) == "no_contact" and est(grip[0]) == "gripping"
    path = default_path(tmp_path / "model")
    assert path == tmp_path / "model.force.json"
    est.save(path)
    back = ForceStateEstimator.load(path)
    assert back.to_dict() == est.to_dict()
    with pytest.raises(ValueError, match="not clearly above rest"):
        ForceStateEstimator.calibrate(rest, rest + 0.01)


@pytest.mark.parametrize("content", ["not json", json.dumps({"format": "other"}),
                                     json.dumps({"format": "shared-control-force-estimator",
                                                 "version": 1, "touch_n": 2.0, "grip_n": 1.0,
                                                 "slip_rate_n_s": 1.0, "frame_rate_hz": 20})])
def test_bad_calibration_files_are_refused_by_name(tmp_path, content):
    path = tmp_path / "m.force.json"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(DataFormatError, match=r"m\.force\.json"):
        ForceStateEstimator.load(path)
