"""User-level metrics of a controller's decision stream, frame by frame over whole trials.

What a user of the hand gets is the actuation sent on every 50 ms frame. This module measures
that stream against the trial's truth, the profile's actuation for the true ADL, sub-task and
force state of every frame (``profile.actuation(adl, subtask, force_state)``). The report, the
benchmark (``benchmarks/end_to_end.py``) and the tests share it.

Usage::

    from shared_control.control import SharedController, replay
    from shared_control.experiments import metrics
    ctrl = SharedController(profile).fit(train)
    per_trial = [metrics.evaluate(list(replay(ctrl, t)), metrics.TrialTruth.from_trial(t),
                                  profile) for t in test.trials]
    metrics.summarize(per_trial)          # pooled figures (a plain dict)
    metrics.by_subject(per_trial)         # the same per subject

Definitions (per trial; ``truth[f]`` is the profile's actuation of frame ``f``, ``sent[f]`` the
decision's ``actuation``, safe decisions included):

- **actuation accuracy**: share of frames with ``sent[f] == truth[f]``. Pooled over trials it is
  frame-weighted.
- **chatter**: ``changes`` counts the frames ``f > 0`` with ``sent[f] != sent[f - 1]``;
  ``true_changes`` the same on ``truth``. Reported as changes per minute of stream and as
  ``changes_ratio = changes / true_changes`` (pooled: sums over trials).
- **transition latency**: for every true sub-task boundary ``b`` (first frame of a segment,
  ``b > 0``) where the true actuation changes (``truth[b] != truth[b - 1]``), the time from
  ``b`` to the first frame ``f >= b`` of the same segment from which the right actuation
  stays (``sent == truth`` on the :data:`SETTLE_FRAMES` frames from ``f``, or to the segment's
  end when fewer remain): ``(f - b) / frame_rate_hz`` in ms (0 when the hand switches on the
  boundary frame and stays). A right frame that flickers away does not count. A
  transition is **missed** when no such frame comes before the segment ends or within
  ``latency_cap_ms``; it counts as ``latency_cap_ms`` in the percentiles (a pessimistic,
  right-censored value: p50 equal to the cap means half the transitions were missed) and in
  ``n_missed``. Percentiles use numpy's default linear interpolation.
- **let-go latency**: the same latency over the **let-go transitions** only, those where the
  hand must open on an object it holds: the true actuation at ``b`` is an opening actuation
  and the true force state of frame ``b - 1`` is a held one (``slipping`` or ``gripping``).
  In a replay of recorded trials the force state changes when the recorded hand lets go; in
  the closed loop the prosthesis still grips until the controller opens it, so a hand that
  waits for the contact to change never lets go. Reported as ``letgo_ms_p50``,
  ``letgo_ms_p90`` and ``n_letgo_missed`` (the object still held when the sub-task ends).
- **harmful decisions**: frames where the hand is sent an opening actuation
  (:data:`OPENING_ACTUATIONS`: ``open_hand``, ``relax``, ``release``) while an object is held
  (true force state in :data:`HELD_FORCE_STATES`: ``slipping`` or ``gripping``) and the true
  sub-task is not a **release sub-task**. A release sub-task is one for which the profile
  itself opens the hand in a contact state: ``profile.actuation(adl, s, fs)`` is an opening
  actuation for some ``fs`` in ``touch``, ``slipping``, ``gripping`` (:func:`release_subtasks`:
  the ``release_*`` and ``place_*`` steps of the paper's profile, the reaches and rests whose
  actuation is ``open_hand``/``relax`` whatever the force, and ``realign``/``regrip_bulb``,
  which release a held cap or bulb). With that definition a harmful frame is always a wrong
  frame. ``harmful_events`` counts the maximal runs of consecutive harmful frames (each one a
  possible drop).
- **cause of every wrong frame**, the first rule that applies, in this order
  (:data:`CAUSES`):

  1. ``warmup``: the decision is safe and one of its reasons is ``warming_up``;
  2. ``failsafe``: the decision is safe (another reason, ``protect_grip`` included) and
     either nothing was recalled (``recalled_actuation`` is None) or the recalled actuation was
     the true one: the fail-safe alone cost the frame;
  3. ``policy``: the decision is not safe, its recalled actuation was the true one, yet another
     actuation was sent (the controller's actuation policy, e.g. a dwell still holding the
     previous actuation);
  4. ``adl``: the decided ADL is not the trial's (None counts as wrong); at rest between
     activities (a continuous session), every wrong frame not counted above;
  5. ``lag``: the ADL is right and the decided sub-task is the true *previous* sub-task (the
     label of the latest earlier segment whose label differs from the current one): the tracker
     has not followed the boundary yet;
  6. ``intent``: the ADL is right and the decided sub-task is otherwise wrong (ahead, another
     step, None);
  7. ``recall``: ADL and sub-task right, the recalled actuation is wrong (safe or not).

  The seven counts add up to the wrong frames. The decided sub-task of the frame tracker is the
  fused layer 1 + 2 belief, so ``lag`` and ``intent`` split the sub-task errors by their kind
  rather than by layer.

**Continuous sessions** (:meth:`TrialTruth.from_session`): the truth names the ADL of every
frame, None at rest, where the true actuation is the profile's ``rest_actuation``; rest and
activity segments are segments like any other, so the start of an activity (rest to its first
sub-task) and its end are transitions with a latency.

Aggregation (:func:`summarize`, :func:`by_subject`) pools the per-trial counts (frames,
changes, transitions, causes), so pooled figures are exact sums, never means of means.

The rest of the module runs the streams: :func:`stream_folds` fits a controller per fold of
each subject and replays its held-out trials; :func:`difficulty_sweep` does it at several twin
difficulties for the paper's pipeline and ours; :func:`plot` draws the sweep.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from joblib import Parallel, delayed
from matplotlib.ticker import PercentFormatter

from shared_control._numbers import check_number
from shared_control.control import ADLHysteresis, SegmentTracker, SharedController, replay
from shared_control.data import default_profile
from shared_control.data.synthetic import generate
from shared_control.experiments._metric_inputs import DecisionStream, TrialTruth

__all__ = [
    "CAUSES",
    "HELD_FORCE_STATES",
    "OPENING_ACTUATIONS",
    "SETTLE_FRAMES",
    "DecisionStream",
    "TrialMetrics",
    "TrialTruth",
    "by_adl",
    "by_subject",
    "difficulty_sweep",
    "evaluate",
    "paper_params",
    "plot",
    "release_subtasks",
    "stream_folds",
    "stream_subject",
    "summarize",
    "true_actuations",
]

#: Actuations that open the hand or let go of an object (in the paper's profile).
OPENING_ACTUATIONS: tuple[str, ...] = ("open_hand", "relax", "release")

#: Force states in which the hand holds an object.
HELD_FORCE_STATES: tuple[str, ...] = ("slipping", "gripping")

#: Force states in which the hand touches or holds an object (release sub-task test).
_CONTACT_STATES: tuple[str, ...] = ("touch", "slipping", "gripping")

#: Causes of a wrong frame, in attribution order (see the module docstring).
CAUSES: tuple[str, ...] = ("warmup", "failsafe", "policy", "adl", "lag", "intent", "recall")



def paper_params() -> dict[str, Any]:
    """``SharedController`` parameters of the paper's uncorrected pipeline (fresh objects).

    Segment-end tracking on the raw classifier labels with the DBN's arg-max
    (``SegmentTracker(correction=False)``) and a plain 2-recognition hysteresis on the ADL
    (``ADLHysteresis()``), the sub-task classifier every 5 frames (the schedule these
    baselines were first measured on); everything else at the controller's defaults.
    """
    return {"subtask_tracker": SegmentTracker(correction=False), "adl_tracker": ADLHysteresis(),
            "subtask_every_frames": 5}

#: Frames the right actuation must stay for a transition to count as reached (250 ms).
SETTLE_FRAMES = 5

#: Default cap of a transition latency, ms (one 5 s window).
DEFAULT_LATENCY_CAP_MS = 5000.0


# ----------------------------------------------------------------------------- inputs
# DecisionStream and TrialTruth live in _metric_inputs (imported above).


def release_subtasks(profile: Any, adl: str,
                     opening: Sequence[str] = OPENING_ACTUATIONS) -> frozenset[str]:
    """The sub-tasks of ``adl`` in which the profile itself opens the hand on contact.

    A sub-task is a release sub-task when ``profile.actuation(adl, s, fs)`` is in ``opening``
    for at least one contact force state (``touch``, ``slipping``, ``gripping``).

    Raises
    ------
    UnknownLabelError
        If the profile does not know ``adl``.
    """
    opening = frozenset(opening)
    return frozenset(s for s in profile.subtasks(adl)
                     if any(profile.actuation(adl, s, fs) in opening for fs in _CONTACT_STATES))


def true_actuations(profile: Any, truth: TrialTruth) -> tuple[str, ...]:
    """The profile's actuation of every frame of ``truth``.

    Raises
    ------
    UnknownLabelError
        For an ADL, sub-task or force state the profile does not know.
    """
    cache: dict[tuple[str | None, str, str], str] = {}
    out = []
    rest = profile.rest_actuation
    for adl, s, fs in zip(truth.frame_adl, truth.subtask, truth.force_state, strict=True):
        if adl is None:  # at rest between activities
            out.append(rest)
            continue
        key = (adl, s, fs)
        a = cache.get(key)
        if a is None:
            a = cache[key] = profile.actuation(adl, s, fs)
        out.append(a)
    return tuple(out)


# ----------------------------------------------------------------------------- per trial
@dataclass
class TrialMetrics:
    """The metrics of one trial (counts, so that trials can be pooled exactly).

    Attributes
    ----------
    subject, adl : str
        Whose trial and which ADL.
    trial : int
        Trial number.
    n_frames : int
        Frames of the trial.
    frame_rate_hz : float
        Frame rate, Hz.
    n_correct : int
        Frames whose sent actuation is the true one.
    n_safe : int
        Safe decisions (right or wrong).
    changes, true_changes : int
        Actuation changes of the sent stream and of the truth.
    latencies_ms : ndarray of float
        One latency per measured transition, ms; a missed transition holds the cap.
    missed : ndarray of bool
        Which transitions were missed (never right within the segment and the cap).
    letgo : ndarray of bool
        Which transitions are let-go transitions (see the module docstring).
    harmful_frames, harmful_events : int
        Harmful frames and maximal runs of them.
    causes : dict
        Wrong frames per cause (keys :data:`CAUSES`, in that order).
    harmful_causes : dict
        Harmful frames per cause (same keys; a harmful frame is a wrong frame).
    frame_cause : tuple of str
        The cause of every frame ("" for a right frame).
    """

    subject: str
    adl: str
    trial: int
    n_frames: int
    frame_rate_hz: float
    n_correct: int
    n_safe: int
    changes: int
    true_changes: int
    latencies_ms: np.ndarray
    missed: np.ndarray
    harmful_frames: int
    harmful_events: int
    causes: dict[str, int] = field(default_factory=dict)
    harmful_causes: dict[str, int] = field(default_factory=dict)
    frame_cause: tuple[str, ...] = ()
    letgo: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def accuracy(self) -> float:
        """Share of frames with the right actuation (nan for an empty trial)."""
        return self.n_correct / self.n_frames if self.n_frames else float("nan")

    @property
    def duration_s(self) -> float:
        """Length of the trial, s."""
        return self.n_frames / self.frame_rate_hz


def _previous_labels(truth: TrialTruth) -> list[str | None]:
    """Per frame, the label of the latest earlier segment whose label differs from its own."""
    out: list[str | None] = []
    prev: str | None = None  # previous different label, as of the current segment
    cur_label: str | None = None
    cur_seg: int | None = None
    for s, g in zip(truth.subtask, truth.segment, strict=True):
        if g != cur_seg:
            if cur_label is not None and s != cur_label:
                prev = cur_label
            cur_label, cur_seg = s, g
        out.append(prev)
    return out


def evaluate(decisions: DecisionStream | Iterable[Any], truth: TrialTruth, profile: Any, *,
             opening: Sequence[str] = OPENING_ACTUATIONS,
             held: Sequence[str] = HELD_FORCE_STATES,
             latency_cap_ms: float = DEFAULT_LATENCY_CAP_MS) -> TrialMetrics:
    """Every metric of one trial (definitions in the module docstring).

    Parameters
    ----------
    decisions : DecisionStream or iterable of Decision
        The controller's decisions, one per frame of the trial.
    truth : TrialTruth
        The trial's truth.
    profile : Profile
        The user's profile (the true actuation and the release sub-tasks).
    opening : sequence of str
        Actuations that open or release the hand.
    held : sequence of str
        Force states in which an object is held.
    latency_cap_ms : float
        Longest transition latency counted, ms; later (or never) is a missed transition.

    Returns
    -------
    TrialMetrics

    Raises
    ------
    ValueError
        If the stream and the truth differ in length, or ``latency_cap_ms`` is not positive.
    UnknownLabelError
        If the truth names an ADL, sub-task or force state the profile does not know.
    """
    stream = decisions if isinstance(decisions, DecisionStream) else \
        DecisionStream.from_decisions(decisions)
    n = len(truth)
    if len(stream) != n:
        raise ValueError(f"the decision stream has {len(stream)} frames but trial "
                         f"{truth.subject}/{truth.adl}/{truth.trial} has {n}")
    cap = check_number(latency_cap_ms, "latency_cap_ms", low=0.0, low_open=True)
    want = true_actuations(profile, truth)
    sent = stream.actuation
    right = [a == w for a, w in zip(sent, want, strict=True)]

    changes = sum(sent[f] != sent[f - 1] for f in range(1, n))
    true_changes = sum(want[f] != want[f - 1] for f in range(1, n))

    # Transition latency: boundaries where the true actuation changes.
    period_ms = 1000.0 / truth.frame_rate_hz
    seg = truth.segment
    lat, miss, letgo = [], [], []
    opening_set, held_set = frozenset(opening), frozenset(held)
    starts = [f for f in range(1, n) if seg[f] != seg[f - 1]]
    ends = [*starts[1:], n] if starts else []  # a stream inside one segment: no transition
    for b, e in zip(starts, ends, strict=True):
        if want[b] == want[b - 1]:
            continue
        letgo.append(want[b] in opening_set and truth.force_state[b - 1] in held_set)
        first = next((f for f in range(b, e)
                      if all(right[f:min(f + SETTLE_FRAMES, e)])), None)
        ms = None if first is None else (first - b) * period_ms
        if ms is None or ms > cap:
            lat.append(float(cap))
            miss.append(True)
        else:
            lat.append(float(ms))
            miss.append(False)

    # Harmful frames: opening while held outside a release sub-task.
    releases = {a: release_subtasks(profile, a, opening_set)
                for a in set(truth.frame_adl) if a is not None}
    harmful = [sent[f] in opening_set and truth.force_state[f] in held_set
               and truth.frame_adl[f] is not None
               and truth.subtask[f] not in releases[truth.frame_adl[f]] for f in range(n)]
    events = sum(h and (f == 0 or not harmful[f - 1]) for f, h in enumerate(harmful))

    # Cause of every wrong frame, first rule that applies.
    prev = _previous_labels(truth)
    causes = dict.fromkeys(CAUSES, 0)
    frame_cause = []
    for f in range(n):
        if right[f]:
            frame_cause.append("")
            continue
        safe = stream.safe[f]
        reasons = stream.reason[f].split("+") if stream.reason[f] else []
        recalled = stream.recalled[f]
        if safe and "warming_up" in reasons:
            c = "warmup"
        elif safe and (recalled is None or recalled == want[f]):
            c = "failsafe"
        elif not safe and recalled == want[f]:
            c = "policy"
        elif truth.frame_adl[f] is None or stream.adl[f] != truth.frame_adl[f]:
            c = "adl"
        elif stream.subtask[f] != truth.subtask[f]:
            c = "lag" if prev[f] is not None and stream.subtask[f] == prev[f] else "intent"
        else:
            c = "recall"
        causes[c] += 1
        frame_cause.append(c)
    harmful_causes = dict.fromkeys(CAUSES, 0)
    for f in range(n):
        if harmful[f]:
            harmful_causes[frame_cause[f]] += 1

    return TrialMetrics(
        subject=truth.subject, adl=truth.adl, trial=truth.trial, n_frames=n,
        frame_rate_hz=truth.frame_rate_hz, n_correct=int(sum(right)),
        n_safe=int(sum(stream.safe)), changes=int(changes), true_changes=int(true_changes),
        latencies_ms=np.asarray(lat, dtype=np.float64), missed=np.asarray(miss, dtype=bool),
        harmful_frames=int(sum(harmful)), harmful_events=int(events), causes=causes,
        harmful_causes=harmful_causes, frame_cause=tuple(frame_cause),
        letgo=np.asarray(letgo, dtype=bool),
    )


# ----------------------------------------------------------------------------- pooling
def _ratio(a: float, b: float) -> float:
    return float(a / b) if b else float("nan")


def summarize(trials: Iterable[TrialMetrics]) -> dict[str, Any]:
    """Pooled metrics of several trials, as a JSON-serialisable dict.

    Keys: ``n_trials``, ``n_frames``, ``duration_s``, ``accuracy``, ``safe_share``,
    ``changes``, ``true_changes``, ``changes_per_min``, ``true_changes_per_min``,
    ``changes_ratio``, ``n_transitions``, ``n_missed``, ``latency_ms_p50``,
    ``latency_ms_p90``, ``latency_ms_mean`` (missed ones at the cap), ``n_letgo``,
    ``n_letgo_missed``, ``letgo_ms_p50``, ``letgo_ms_p90`` (the let-go transitions alone),
    ``harmful_frames``,
    ``harmful_events``, ``harmful_causes`` (harmful frames per cause), ``wrong_frames``,
    ``causes`` (wrong frames per cause) and ``cause_share`` (per cause, share of *all*
    frames, so accuracy + the shares = 1).
    Ratios of empty totals are nan.
    """
    ts = list(trials)
    n = sum(t.n_frames for t in ts)
    dur = sum(t.duration_s for t in ts)
    ch = sum(t.changes for t in ts)
    tch = sum(t.true_changes for t in ts)
    lat = np.concatenate([t.latencies_ms for t in ts]) if ts else np.zeros(0)
    miss = np.concatenate([t.missed for t in ts]) if ts else np.zeros(0, dtype=bool)
    go = np.concatenate([t.letgo for t in ts]) if ts else np.zeros(0, dtype=bool)
    go_lat, go_miss = lat[go], miss[go]
    causes = {c: sum(t.causes.get(c, 0) for t in ts) for c in CAUSES}
    nan = float("nan")
    return {
        "n_trials": len(ts),
        "n_frames": int(n),
        "duration_s": float(dur),
        "accuracy": _ratio(sum(t.n_correct for t in ts), n),
        "safe_share": _ratio(sum(t.n_safe for t in ts), n),
        "changes": int(ch),
        "true_changes": int(tch),
        "changes_per_min": _ratio(ch, dur / 60.0),
        "true_changes_per_min": _ratio(tch, dur / 60.0),
        "changes_ratio": _ratio(ch, tch),
        "n_transitions": int(lat.size),
        "n_missed": int(miss.sum()),
        "latency_ms_p50": float(np.percentile(lat, 50)) if lat.size else nan,
        "latency_ms_p90": float(np.percentile(lat, 90)) if lat.size else nan,
        "latency_ms_mean": float(lat.mean()) if lat.size else nan,
        "n_letgo": int(go_lat.size),
        "n_letgo_missed": int(go_miss.sum()),
        "letgo_ms_p50": float(np.percentile(go_lat, 50)) if go_lat.size else nan,
        "letgo_ms_p90": float(np.percentile(go_lat, 90)) if go_lat.size else nan,
        "harmful_frames": int(sum(t.harmful_frames for t in ts)),
        "harmful_events": int(sum(t.harmful_events for t in ts)),
        "harmful_causes": {c: sum(t.harmful_causes.get(c, 0) for t in ts) for c in CAUSES},
        "wrong_frames": int(sum(causes.values())),
        "causes": causes,
        "cause_share": {c: _ratio(v, n) for c, v in causes.items()},
    }


def by_subject(trials: Iterable[TrialMetrics]) -> dict[str, dict[str, Any]]:
    """:func:`summarize` per subject, subjects in first-seen order."""
    groups: dict[str, list[TrialMetrics]] = {}
    for t in trials:
        groups.setdefault(t.subject, []).append(t)
    return {s: summarize(g) for s, g in groups.items()}


def by_adl(trials: Iterable[TrialMetrics]) -> dict[str, dict[str, Any]]:
    """:func:`summarize` per ADL, ADLs in first-seen order."""
    groups: dict[str, list[TrialMetrics]] = {}
    for t in trials:
        groups.setdefault(t.adl, []).append(t)
    return {a: summarize(g) for a, g in groups.items()}


# ----------------------------------------------------------------------------- streaming
def _fit_and_replay(data, profile, subject, test_trial_nos, params, latency_cap_ms, on_fold):
    """One fold: fit on the subject's other trials, replay the test trials."""
    test = data.select(trials=list(test_trial_nos))
    train = data.exclude(trials=list(test_trial_nos))
    t0 = time.perf_counter()
    ctrl = SharedController(profile, **params).fit(train)
    if hasattr(ctrl, "precompute_recall"):
        ctrl.precompute_recall()
    t1 = time.perf_counter()
    ms = [evaluate(DecisionStream.from_decisions(replay(ctrl, t)), TrialTruth.from_trial(t),
                   profile, latency_cap_ms=latency_cap_ms)
          for t in test.trials]
    t2 = time.perf_counter()
    extra = None if on_fold is None else on_fold(ctrl, test, subject)
    return {"subject": subject, "test_trials": list(test_trial_nos), "metrics": ms,
            "fit_s": t1 - t0, "replay_s": t2 - t1, "extra": extra}


def _folds(data, folds: str) -> list[list[int]]:
    nos = sorted({t.trial for t in data.trials})
    if len(nos) < 2:
        raise ValueError(f"need at least two trial numbers per subject, got {nos}")
    if folds == "loto":
        return [[k] for k in nos]
    if folds == "last":
        return [[nos[-1]]]
    raise ValueError(f"folds must be 'loto' or 'last', got {folds!r}")


def stream_folds(dataset: Any, profile: Any, subjects: Sequence[str] | None = None, *,
                 folds: str = "last", controller_params: Mapping[str, Any] | None = None,
                 latency_cap_ms: float = DEFAULT_LATENCY_CAP_MS, n_jobs: int = 1,
                 on_fold: Any = None, first: Any = None) -> list[dict[str, Any]]:
    """Fit a controller per fold of every subject and replay the fold's held-out trials.

    A prosthesis is fitted to its user: every fold fits
    ``SharedController(profile, **controller_params)`` on one subject's own training trials
    (all ADLs) and replays each held-out trial from a fresh stream (``control.replay``).

    Parameters
    ----------
    dataset : Dataset
        Recordings.
    profile : Profile
        The user's profile.
    subjects : sequence of str, optional
        Subjects to stream (default: all of the dataset's).
    folds : {"last", "loto"}
        ``"last"``: train on every trial number but the last, test the last (one fit per
        subject); ``"loto"``: leave-one-trial-out over the trial numbers (one fit per trial
        number).
    controller_params : mapping, optional
        ``SharedController`` keyword arguments (``dim``, ``n_kernels``, ``random_state``, ...).
    latency_cap_ms : float
        Passed to :func:`evaluate`.
    n_jobs : int
        Folds fitted in parallel (joblib processes; 1 runs in this process).
    on_fold : callable, optional
        ``on_fold(controller, test_dataset, subject)`` called in the fold's process after the
        replays (e.g. a closed-loop run); its (picklable) result is the fold's ``extra``.
    first : callable, optional
        ``first(subject, test_trials) -> bool``: folds for which it is true are dispatched to
        the workers before the others (the long ones, e.g. those ``on_fold`` plays in closed
        loop: started last, one of them kept a worker busy while the other idled). The
        result keeps the (subject, fold) order.

    Returns
    -------
    list of dict
        One per fold, in (subject, fold) order: ``subject``, ``test_trials`` (trial numbers),
        ``metrics`` (a :class:`TrialMetrics` per held-out trial), ``fit_s``, ``replay_s``
        (wall seconds) and ``extra``.

    Raises
    ------
    ValueError
        If a subject is not in the dataset or has fewer than two trial numbers, or ``folds``
        is unknown.
    """
    names = list(dataset.subjects) if subjects is None else [str(s) for s in subjects]
    params = dict(controller_params or {})
    jobs = []
    for s in names:
        data = dataset.select(subject=s)
        if not len(data):
            raise ValueError(f"subject {s!r} is not in the dataset "
                             f"(subjects: {', '.join(dataset.subjects)})")
        jobs += [(data, profile, s, f, params, latency_cap_ms, on_fold)
                 for f in _folds(data, folds)]
    if n_jobs == 1 or len(jobs) == 1:
        return [_fit_and_replay(*j) for j in jobs]

    order = list(range(len(jobs)))
    if first is not None:  # a stable sort: the marked folds first, each group in order
        order.sort(key=lambda i: not first(jobs[i][2], list(jobs[i][3])))
    out = Parallel(n_jobs=n_jobs)(delayed(_fit_and_replay)(*jobs[i]) for i in order)
    parts: list[dict[str, Any]] = [{}] * len(jobs)
    for i, part in zip(order, out, strict=True):
        parts[i] = part
    return parts


def stream_subject(dataset: Any, profile: Any, subject: str, *, folds: str = "last",
                   controller_params: Mapping[str, Any] | None = None,
                   latency_cap_ms: float = DEFAULT_LATENCY_CAP_MS,
                   n_jobs: int = 1) -> list[TrialMetrics]:
    """The :class:`TrialMetrics` of one subject's held-out trials (:func:`stream_folds`)."""
    parts = stream_folds(dataset, profile, [subject], folds=folds,
                         controller_params=controller_params, latency_cap_ms=latency_cap_ms,
                         n_jobs=n_jobs)
    return [m for p in parts for m in p["metrics"]]


def difficulty_sweep(levels: Sequence[float] = (1.0, 1.25, 1.5, 2.0), *, profile: Any = None,
                     n_subjects: int = 4, n_trials: int = 5, seed: int = 0,
                     tuning_subjects: Sequence[str] = ("S1", "S2"),
                     report_subjects: Sequence[str] = ("S3", "S4"), folds: str = "last",
                     pipelines: Mapping[str, Mapping[str, Any]] | None = None,
                     controller_params: Mapping[str, Any] | None = None,
                     include_tuning: bool = False, adls: Sequence[str] | None = None,
                     n_jobs: int = 1) -> dict[str, Any]:
    """Per-frame actuation accuracy of the paper's pipeline and ours over twin difficulties.

    At each difficulty the synthetic twin is generated
    (``synthetic.generate(profile, n_subjects, n_trials, seed=seed, difficulty=d)``) and every
    pipeline is fitted per subject and replayed (:func:`stream_subject`) on the
    ``report_subjects`` (held out: the controller's settings were chosen on
    ``tuning_subjects``, which are measured only with ``include_tuning``).

    Parameters
    ----------
    levels : sequence of float
        Twin difficulties (1 is calibrated to the paper).
    profile : Profile, optional
        Default: ``default_profile()``.
    n_subjects, n_trials, seed : int
        Twin size and seed.
    tuning_subjects, report_subjects : sequence of str
        Subjects the settings were tuned on, and the ones reported.
    folds : {"last", "loto"}
        See :func:`stream_subject`.
    pipelines : mapping, optional
        Name -> ``SharedController`` parameters; default ``{"paper": paper_params(),
        "ours": {}}`` (ours = the controller's defaults).
    controller_params : mapping, optional
        Parameters common to every pipeline (``dim``, ``n_kernels``, ``random_state``).
    include_tuning : bool
        Also measure the tuning subjects (reported apart).
    adls : sequence of str, optional
        Only these ADLs of the twin (default: all; fewer for a quick look).
    n_jobs : int
        Folds in parallel.

    Returns
    -------
    dict
        ``levels``, ``pipelines`` (names), ``report_subjects``, ``tuning_subjects``, and
        ``results[name]``: one entry per level with ``difficulty``, ``accuracy`` (pooled over
        the report subjects), ``per_subject`` (accuracy), and ``summary`` (:func:`summarize`);
        with ``include_tuning`` also ``tuning_accuracy``.

    Raises
    ------
    ValueError
        For no level, a level outside the generator's range, or unknown subjects.
    """
    prof = default_profile() if profile is None else profile
    levels = [float(x) for x in levels]
    if not levels:
        raise ValueError("levels must hold at least one difficulty")
    pipes = {"paper": paper_params(), "ours": {}} if pipelines is None else \
        {str(k): dict(v) for k, v in pipelines.items()}
    common = dict(controller_params or {})
    subjects = list(report_subjects) + (list(tuning_subjects) if include_tuning else [])
    out: dict[str, Any] = {"levels": levels, "pipelines": list(pipes),
                           "report_subjects": list(report_subjects),
                           "tuning_subjects": list(tuning_subjects), "folds": folds,
                           "results": {name: [] for name in pipes}}
    for d in levels:
        data = generate(prof, n_subjects=n_subjects, n_trials=n_trials, seed=seed, difficulty=d,
                        adls=adls)
        missing = [s for s in subjects if s not in data.subjects]
        if missing:
            raise ValueError(f"subjects {missing} are not in the twin ({data.subjects})")
        for name, params in pipes.items():
            per: dict[str, list[TrialMetrics]] = {s: [] for s in subjects}
            for part in stream_folds(data, prof, subjects, folds=folds,
                                     controller_params=common | params, n_jobs=n_jobs):
                per[part["subject"]] += part["metrics"]
            rep = [m for s in report_subjects for m in per[s]]
            entry = {"difficulty": d, "accuracy": summarize(rep)["accuracy"],
                     "per_subject": {s: summarize(per[s])["accuracy"] for s in subjects},
                     "summary": summarize(rep)}
            if include_tuning:
                entry["tuning_accuracy"] = summarize(
                    [m for s in tuning_subjects for m in per[s]])["accuracy"]
            out["results"][name].append(entry)
    return out


def plot(result: Mapping[str, Any], path: str | Path, *, chance: float | None = None,
         targets: Mapping[float, float] | None = None) -> None:
    """The difficulty sweep as a PNG: accuracy per level, one line per pipeline.

    Parameters
    ----------
    result : dict
        What :func:`difficulty_sweep` returned.
    path : str or Path
        Output file.
    chance : float, optional
        A chance level of the per-frame actuation (a fraction), drawn as a dotted line (e.g.
        one over the profile's actuations).
    targets : mapping of float to float, optional
        Difficulty -> target accuracy, drawn as markers.
    """
    matplotlib.use("Agg")

    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    styles = {"paper": ("#dd8452", "o", "paper's uncorrected pipeline", -14),
              "ours": ("#55a868", "s", "ours (controller defaults)", 7)}
    for name, rows in result["results"].items():
        colour, marker, label, dy = styles.get(name, (None, "^", name, 7))
        xs = [r["difficulty"] for r in rows]
        ys = [r["accuracy"] for r in rows]
        ax.plot(xs, ys, marker=marker, color=colour, label=label)
        for x, y in zip(xs, ys, strict=True):
            # Beside the point where a target marker sits above it, so the two do not overlap.
            side = bool(targets) and x in targets and dy > 0
            ax.annotate(f"{y:.1%}", (x, y), textcoords="offset points",
                        xytext=(14, -3) if side else (0, dy), ha="left" if side else "center",
                        fontsize=9, color=colour)
    if targets:
        tx = sorted(targets)
        ax.plot(tx, [targets[x] for x in tx], ls="none", marker="_", ms=22, mew=2.5,
                color="0.15", label="target (held-out subjects)")
    if chance is not None:
        ax.axhline(chance, color="0.3", ls=":", lw=1.5,
                   label=f"chance: uniform over the actuations ({chance:.1%})")
    ax.set_xlabel("twin difficulty (1 = calibrated to the paper)", fontsize=10)
    ax.set_ylabel("per-frame actuation accuracy (%)", fontsize=10)
    ax.set_ylim(0, 1.04)
    ax.yaxis.set_major_formatter(PercentFormatter(xmax=1, decimals=0))
    ax.tick_params(labelsize=10)
    ax.set_xticks(list(result.get("levels") or sorted({r["difficulty"] for rows in
                                                       result["results"].values()
                                                       for r in rows})))
    ax.grid(alpha=0.3)
    subjects = ", ".join(result.get("report_subjects", []))
    held = result.get("report_is_held_out", True)
    ax.set_title("Streaming actuation accuracy vs twin difficulty "
                 f"({'held out' if held else 'not held out'}: {subjects}; "
                 f"{'last trial replayed' if result.get('folds', 'last') == 'last' else 'loto'})",
                 fontsize=10)
    fig.legend(loc="outside lower center", ncol=2, fontsize=10, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)
