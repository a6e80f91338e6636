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
  ``b`` to the first frame ``f >= b`` of the same segment with ``sent[f] == truth[f]``:
  ``(f - b) / frame_rate_hz`` in ms (0 when the hand switches on the boundary frame). A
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
  4. ``adl``: the decided ADL is not the trial's (None counts as wrong);
  5. ``lag``: the ADL is right and the decided sub-task is the true *previous* sub-task (the
     label of the latest earlier segment whose label differs from the current one): the tracker
     has not followed the boundary yet;
  6. ``intent``: the ADL is right and the decided sub-task is otherwise wrong (ahead, another
     step, None);
  7. ``recall``: ADL and sub-task right, the recalled actuation is wrong (safe or not).

  The seven counts add up to the wrong frames. The decided sub-task of the frame tracker is the
  fused layer 1 + 2 belief, so ``lag`` and ``intent`` split the sub-task errors by their kind
  rather than by layer.

Aggregation (:func:`summarize`, :func:`by_subject`) pools the per-trial counts (frames,
changes, transitions, causes), so pooled figures are exact sums, never means of means.

The rest of the module runs the streams: :func:`stream_folds` fits a controller per fold of
each subject and replays its held-out trials; :func:`difficulty_sweep` does it at several twin
difficulties for the paper's pipeline and ours; :func:`plot` draws the sweep.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shared_control.experiments._metric_inputs import DecisionStream, TrialTruth

__all__ = [
    "CAUSES",
    "HELD_FORCE_STATES",
    "OPENING_ACTUATIONS",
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
    from shared_control.control import ADLHysteresis, SegmentTracker

    return {"subtask_tracker": SegmentTracker(correction=False), "adl_tracker": ADLHysteresis(),
            "subtask_every_frames": 5}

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
    cache: dict[tuple[str, str], str] = {}
    out = []
    for s, fs in zip(truth.subtask, truth.force_state, strict=True):
        key = (s, fs)
        a = cache.get(key)
        if a is None:
            a = cache[key] = profile.actuation(truth.adl, s, fs)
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
    cap = latency_cap_ms
    if isinstance(cap, bool) or not isinstance(cap, int | float) or not cap > 0 \
            or not np.isfinite(cap):
        raise ValueError(f"latency_cap_ms must be a positive number, got {cap!r}")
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
        first = next((f for f in range(b, e) if right[f]), None)
        ms = None if first is None else (first - b) * period_ms
        if ms is None or ms > cap:
            lat.append(float(cap))
            miss.append(True)
        else:
            lat.append(float(ms))
            miss.append(False)

    # Harmful frames: opening while held outside a release sub-task.
    releases = release_subtasks(profile, truth.adl, opening_set)
    harmful = [sent[f] in opening_set and truth.force_state[f] in held_set
               and truth.subtask[f] not in releases for f in range(n)]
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
        elif stream.adl[f] != truth.adl:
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


# The streaming runs (folds, the difficulty sweep and its figure) live beside this module.
from shared_control.experiments._metric_runs import (  # noqa: E402
    difficulty_sweep,
    plot,
    stream_folds,
    stream_subject,
)
