"""ForceStateDetector on synthetic contact readings."""

import numpy as np
import pytest

from shared_control.data import FORCE_STATES
from shared_control.sim import ForceStateDetector


@pytest.fixture
def det():
    return ForceStateDetector(touch_threshold_n=0.05, grip_threshold_n=1.0, slip_speed_m_s=0.03)


def test_states_are_the_data_layer_vocabulary(det):
    import shared_control.sim as sim

    assert not hasattr(sim, "FORCE_STATES")  # one vocabulary, in shared_control.data
    readings = [det.read(np.zeros((0, 3))), det.read([[0, 5.0, 0]]),
                det.read([[0, 1.0, 0], [0, -1.0, 0]]),
                det.read([[0, 1.0, 0], [0, -1.0, 0]], slip_speed_m_s=0.1)]
    assert [r.state for r in readings] == ["no_contact", "touch", "gripping", "slipping"]
    assert {r.state for r in readings} == set(FORCE_STATES)


def test_no_contact_for_empty_or_tiny_forces(det):
    assert det.classify(np.zeros((0, 3))) == "no_contact"
    assert det.classify([[0.01, 0.0, 0.0], [0.0, -0.02, 0.0]]) == "no_contact"


def test_single_contact_is_touch_even_when_strong(det):
    assert det.classify([[0.0, 5.0, 0.0]]) == "touch"


def test_same_side_contacts_are_touch(det):
    # Two fingers pushing the same way: pushing, not squeezing.
    r = det.read([[0.0, 2.0, 0.0], [0.3, 2.0, 0.0]])
    assert r.state == "touch" and not r.opposing and r.n_contacts == 2


def test_weak_opposing_contacts_are_touch(det):
    assert det.classify([[0.0, 0.3, 0.0], [0.0, -0.3, 0.0]]) == "touch"
    # ...unless the object slides between them: a loose grip that slips.
    assert det.classify([[0.0, 0.3, 0.0], [0.0, -0.3, 0.0]], slip_speed_m_s=0.1) == "slipping"


def test_opposing_contacts_with_force_are_gripping(det):
    r = det.read([[0.0, 1.0, 0.0], [0.0, -1.0, 0.1]], slip_speed_m_s=0.005)
    assert r.state == "gripping" and r.opposing
    assert r.total_force_n == pytest.approx(1.0 + np.sqrt(1.01))


def test_grip_with_relative_motion_is_slipping(det):
    forces = [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]
    assert det.classify(forces, slip_speed_m_s=0.05) == "slipping"
    assert det.classify(forces, slip_speed_m_s=0.02) == "gripping"


def test_thresholds_are_respected():
    strict = ForceStateDetector(grip_threshold_n=5.0)
    forces = [[0.0, 1.5, 0.0], [0.0, -1.5, 0.0]]
    assert strict.classify(forces) == "touch"
    assert ForceStateDetector(grip_threshold_n=2.0).classify(forces) == "gripping"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"touch_threshold_n": 0.0},
        {"grip_threshold_n": -1.0},
        {"slip_speed_m_s": float("nan")},
        {"touch_threshold_n": 2.0, "grip_threshold_n": 1.0},
        {"opposing_angle_deg": 45.0},
    ],
)
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        ForceStateDetector(**kwargs)


def test_non_finite_readings_raise(det):
    with pytest.raises(ValueError, match="finite"):
        det.classify([[np.nan, 0.0, 0.0]])


def test_one_sided_push_of_a_moving_object_is_touch(det):
    assert det.classify([[0.0, 3.0, 0.0]], slip_speed_m_s=0.5) == "touch"
