"""The benchmarks' JSON output: settings built from ``--params`` are written back in that form."""

import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def scripts():
    sys.path.insert(0, str(BENCH))
    try:
        import controller_tick
        import end_to_end
        yield end_to_end, controller_tick
    finally:
        sys.path.remove(str(BENCH))


def test_parameter_objects_round_trip_through_the_json_report(scripts):
    end_to_end, controller_tick = scripts
    given = {"subtask_every_frames": 2,
             "subtask_tracker": {"FrameTracker": {"recent_weight": 1.0}}}
    params = controller_tick.settings(json.dumps(given))
    text = json.dumps({"controller": params}, default=end_to_end._jsonable)
    written = json.loads(text)["controller"]
    assert written["subtask_every_frames"] == 2
    assert written["subtask_tracker"]["FrameTracker"]["recent_weight"] == 1.0
    again = controller_tick.settings(json.dumps(written))
    assert again["subtask_tracker"].get_params() == params["subtask_tracker"].get_params()


def test_numpy_numbers_become_floats(scripts):
    import numpy as np

    end_to_end, _ = scripts
    assert json.loads(json.dumps({"x": np.float32(0.5)}, default=end_to_end._jsonable)) == \
        {"x": 0.5}
