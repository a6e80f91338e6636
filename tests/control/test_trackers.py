"""FrameTracker on a hand-made four-step ADL: the let-go sub-tasks and ``own_grip``.

reach -> grasp -> place -> release; the profile opens in reach and release on a grip; in the
training frames place grips and release does not (the recorded hand let go at once).
"""

from __future__ import annotations

import numpy as np
import pytest

from shared_control.control import FrameTracker
from shared_control.control._letgo import letgo_predecessors, letgo_subtasks
from shared_control.control._trackers import AdlView, Timing
from shared_control.data import FORCE_STATES

LABELS = ("reach", "grasp", "place", "release")
OPENS = [True, False, False, True]
CHAIN = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [0.25, 0.25, 0.25, 0.25]])
# P(force state | sub-task), columns no_contact, touch, slipping, gripping.
FORCE = np.array([[0.9, 0.1, 0.0, 0.0], [0.1, 0.3, 0.1, 0.5], [0.0, 0.05, 0.05, 0.9],
                  [0.6, 0.38, 0.01, 0.01]])
GRIP = FORCE_STATES.index("gripping")


def view(**kw) -> AdlView:
    n = len(LABELS)
    v = AdlView(LABELS, np.array([1.0, 0, 0, 0]), CHAIN, CHAIN, np.zeros(n),
                np.full(n, 30.0), np.full(n, 0.25), None, force=FORCE, **kw)
    v.letgo_after = letgo_predecessors(OPENS, CHAIN, CHAIN, FORCE)
    v.letgo = v.letgo_after >= 0
    return v


def test_only_the_release_after_a_hold_is_a_letgo():
    assert letgo_subtasks(OPENS, CHAIN, CHAIN, FORCE).tolist() == [False, False, False, True]
    # the release lets go after place (index 2)
    assert letgo_predecessors(OPENS, CHAIN, CHAIN, FORCE).tolist() == [-1, -1, -1, 2]
    # A release that follows nothing held is not one (the place never grips).
    dry = FORCE.copy()
    dry[2] = [0.7, 0.3, 0.0, 0.0]
    assert not letgo_subtasks(OPENS, CHAIN, CHAIN, dry).any()
    # Nor is a sub-task the chain barely enters.
    weak = CHAIN.copy()
    weak[2] = [0.0, 0.0, 0.9, 0.1]
    np.fill_diagonal(weak, 0.0)
    assert not letgo_subtasks(OPENS, weak, weak, FORCE)[3]


RELEASE = np.array([0.02, 0.02, 0.06, 0.9])  # "release", 15 times more likely than place


def _release_belief(own_grip: float, start: int = 2, v: AdlView | None = None) -> float:
    """Belief in release after the classifier has said "release" for 4 ticks while the hand
    still grips, after one tick that made ``start`` (place) the tracked sub-task."""
    run = FrameTracker(force_weight=1.0, own_grip=own_grip).start(
        view() if v is None else v, Timing(3, 100, 100, 40))
    onehot = np.full(4, 0.001)
    onehot[start] = 1.0
    run.belief = onehot / onehot.sum()
    run.tick(onehot / onehot.sum(), 97, GRIP)
    assert run.current == start
    for k in range(4):
        run.tick(RELEASE, 100 + 3 * k, GRIP)
    return float(run.belief[3])


def test_own_grip_lets_a_gripping_hand_move_on_to_the_release():
    stuck, half, free = _release_belief(0.0), _release_belief(0.5), _release_belief(1.0)
    # The training likelihood (0.01 against 0.9 for a grip) outweighs the classifier and
    # keeps the belief in place; with the grip discounted the belief moves on.
    assert stuck < 0.1
    assert half > 0.5
    assert free > half


def _from_reach(v: AdlView) -> float:
    run = FrameTracker(force_weight=1.0, own_grip=0.5).start(
        v, Timing(3, 100, 100, 40))
    onehot = np.array([1.0, 0.001, 0.001, 0.001])
    run.belief = onehot / onehot.sum()
    run.tick(run.belief, 97, FORCE_STATES.index("no_contact"))
    assert run.current == 0
    for k in range(4):
        run.tick(RELEASE, 100 + 3 * k, GRIP)
    return float(run.belief[3])


def test_own_grip_waits_for_the_held_subtask_the_release_follows():
    # The same evidence while the tracker is still in the reach (a lace caught by the
    # reaching hand reads as a grip): the grip is not the one the release lets go, so it
    # keeps counting against the release.
    waiting = _from_reach(view())
    # A view without the predecessors (built by hand) discounts the grip from the start.
    v = view()
    v.letgo_after = None
    armed = _from_reach(v)
    assert waiting < 0.5 < armed
    assert _release_belief(0.5, v=v) > 0.5


def test_own_grip_changes_only_the_held_states_of_the_letgo_subtasks():
    from shared_control.control._letgo import own_grip_force

    v = view()
    f = own_grip_force(v.force, v.letgo, 0.5)
    top = FORCE[:3, 2:].max(axis=0)
    assert f[3, 2:] == pytest.approx(np.sqrt(FORCE[3, 2:] * top))
    assert np.array_equal(f[:3], FORCE[:3]) and np.array_equal(f[3, :2], FORCE[3, :2])
    assert own_grip_force(v.force, v.letgo, 0.0) is v.force
    assert own_grip_force(v.force, v.letgo, 1.0)[3, 2:] == pytest.approx(top)


@pytest.mark.parametrize("bad", [-0.1, 1.5, True, "half"])
def test_own_grip_is_checked(bad):
    with pytest.raises(ValueError, match="own_grip"):
        FrameTracker(force_weight=1.0, own_grip=bad).check()


@pytest.mark.parametrize("spread", [None, 6.0])  # memoryless, or gamma durations
def test_a_skipped_period_moves_the_clock_on_without_evidence(spread):
    v = view(duration_std=None if spread is None else np.full(4, spread))
    tracker = FrameTracker()
    reach = np.array([0.9, 0.04, 0.03, 0.03])
    skipped, ticked = (tracker.start(v, Timing(3, 100, 100, 40)) for _ in range(2))
    for run in (skipped, ticked):
        run.skip(97)  # before any classification: nothing to move on
        assert run.belief is None
        for k in range(3):
            run.tick(reach, 100 + 3 * k, 0)
    before = skipped.belief.copy()
    skipped.skip(109)
    # predict only: mass flows on along the chain, the tracked sub-task stays
    assert skipped.current == 0 and skipped.belief[0] < before[0]
    assert skipped.belief.sum() == pytest.approx(1.0)
    # ... as a tick whose evidence says nothing
    ticked.tick(v.class_prior, 109, None)
    assert np.allclose(skipped.belief, ticked.belief)
