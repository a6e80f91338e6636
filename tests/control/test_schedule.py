"""The controller's schedule of heavy work (control._schedule.Schedule)."""

from shared_control.control._schedule import Schedule


def test_adl_frames_and_classifications():
    s = Schedule(warmup=20, window=100, every=3, adl_every=40)
    # partial window: the ADL every 3 frames from the warm-up; then every 40 frames
    assert [n for n in range(0, 101) if s.adl_frame(n)] == [*range(20, 100, 3), 100]
    assert [n for n in range(100, 300) if s.adl_frame(n)] == [100, 140, 180, 220, 260]
    # the classifier: half a period after the window filled, every 3 frames, never on an
    # ADL frame (140 = 100 + 40 is on its phase)
    got = [n for n in range(0, 200) if s.classifies(n)]
    assert got == [n for n in range(101, 200, 3) if n != 140]
    assert s.classifier_phase(140) and not s.classifies(140)


def test_frames_to_the_next_classification():
    s = Schedule(warmup=20, window=100, every=3, adl_every=40)
    # after the ADL frames of a full window: 120 -> 140 are 40 apart, phases 0, 1, 2 repeat
    assert s.frames_to_classification(100) == 1
    assert s.frames_to_classification(140) == 3  # 140 itself skipped, 143 next
    assert s.frames_to_classification(180) == 2  # 182
    assert s.frames_to_classification(220) == 1  # 221
    assert s.frames_to_classification(98) == 3  # the first full window's classification
    assert s.frames_to_classification(50) is None  # none within a period
    # when every classification phase within a period is an ADL frame there is none
    dense = Schedule(warmup=1, window=4, every=2, adl_every=1)
    assert dense.frames_to_classification(4) is None
