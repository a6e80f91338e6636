"""What is sent to the hand: the one place where a frame's actuation is decided.

:class:`ActuationPolicy` turns what the session tracked (ADL, sub-task, confidences) and the
faults it found (sensor, clock, warm-up, window) into the frame's :class:`Decision`:

- **fail-safe**: any fault, no sub-task yet (``no_subtask``), or a layer below its confidence
  threshold (``low_confidence``, the controller's ``confidence_threshold``) sends the
  profile's safe actuation with the reason; so does a frame for which nothing was recalled;
- **grip protection**: while the hand holds an object (force state ``slipping`` or
  ``gripping``) an opening actuation is sent only in a release sub-task of the profile (one in
  which the profile itself opens the hand on contact) whose sub-task confidence is at least
  ``release_confidence``; otherwise the safe actuation goes with reason ``protect_grip``;
- **start actuation**: while the controller warms up (its only fault) and the hand touches
  nothing, the policy sends the actuation a stream most likely starts with instead of the safe
  one: the profile's ``no_contact`` actuation of each ADL's first sub-tasks, weighted by the
  DBN's first-sub-task distribution and an even prior over the ADLs, when that actuation opens
  the hand and has probability >= 0.5. An open hand with nothing in it can neither drop nor
  squeeze anything; with a contact the safe actuation goes as before;
- otherwise layer 3's recalled actuation goes at once.

A dwell on changes, grip protection through a ``touch`` after a hold and the safe actuation
during the warm-up were measured and lost (docs/tuning-log.md); they are not options.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

from shared_control._numbers import check_number
from shared_control.control._decision import LAYERS, Decision
from shared_control.control._windows import HELD_STATES
from shared_control.data import resolve_postures

__all__ = ["HELD_FORCE_STATES", "OPEN_FLEXION", "ActuationPolicy", "opening_actuations",
           "release_subtasks", "start_actuation"]

#: An actuation whose five finger flexions are all at most this (0 open .. 1 closed) opens the
#: hand (the posture truth, ``data.resolve_postures``): ``open_hand`` 0, ``relax`` 0.08-0.27.
OPEN_FLEXION = 0.3

#: Force states in which the hand holds an object (the windows' :data:`HELD_STATES`).
HELD_FORCE_STATES: tuple[str, ...] = HELD_STATES

_CONTACT = ("touch", "slipping", "gripping")


def opening_actuations(profile) -> tuple[str, ...]:
    """The profile's actuations that open the hand: ``release`` and every posture whose finger
    flexions are all at most :data:`OPEN_FLEXION` (``data.resolve_postures``).

    Raises
    ------
    UnknownLabelError
        When an actuation of the profile has no posture (pass ``opening`` explicitly).
    """
    table = resolve_postures(profile.actuations)
    out = []
    for name in profile.actuations:
        p = table[name]
        if isinstance(p, str):
            if p == "release":
                out.append(name)
        elif p.moves_fingers and all(f is not None and f <= OPEN_FLEXION for f in p.flexion):
            out.append(name)
    return tuple(out)


def release_subtasks(profile, adl: str, opening) -> frozenset[str]:
    """Sub-tasks of ``adl`` in which the profile opens the hand in a contact force state."""
    opening = frozenset(opening)
    return frozenset(s for s in profile.subtasks(adl)
                     if any(profile.actuation(adl, s, fs) in opening for fs in _CONTACT))


def start_actuation(profile, initial: dict, opening) -> tuple[str | None, float]:
    """The actuation a stream most likely starts with, and its probability.

    Parameters
    ----------
    profile : Profile
    initial : dict of str to array-like
        For each ADL, the distribution of its first sub-task over ``profile.subtasks(adl)``
        (the DBN's initial distribution); the ADLs get an even prior.
    opening : iterable of str
        The opening actuations (:func:`opening_actuations`).

    Returns
    -------
    actuation : str or None
        The most probable ``no_contact`` actuation of the first sub-tasks when it is an opening
        one with probability >= 0.5; otherwise None (the safe actuation stays).
    probability : float
        Its probability (0 when there is no ADL).
    """
    mass: dict[str, float] = {}
    for adl, dist in initial.items():
        p = np.clip(np.asarray(dist, dtype=np.float64), 0.0, None)
        subs = profile.subtasks(adl)
        if p.shape != (len(subs),) or not p.sum() > 0:
            raise ValueError(f"initial[{adl!r}] must be a distribution over the {len(subs)} "
                             f"sub-tasks of {adl!r}, got shape {p.shape}")
        for s, w in zip(subs, p / p.sum() / len(initial), strict=True):
            a = profile.actuation(adl, s, "no_contact")
            mass[a] = mass.get(a, 0.0) + float(w)
    if not mass:
        return None, 0.0
    best = max(sorted(mass), key=mass.__getitem__)
    ok = best in frozenset(opening) and mass[best] >= 0.5
    return (best if ok else None), mass[best]


class ActuationPolicy(BaseEstimator):
    """Grip protection and the start actuation between layer 3 and the hand (see the module
    docstring).

    Parameters
    ----------
    protect_grip : bool
        Never open a holding hand outside a confident release sub-task.
    release_confidence : float
        Sub-task confidence a release sub-task needs to open a holding hand, in [0, 1].
    opening : sequence of str or None
        The profile's opening actuations (None: :func:`opening_actuations`, from the posture
        truth; give them for a profile whose actuations have no posture).
    """

    def __init__(self, protect_grip: bool = True, release_confidence: float = 0.9,
                 opening=None) -> None:
        self.protect_grip = protect_grip
        self.release_confidence = release_confidence
        self.opening = opening

    def check(self) -> None:
        """Validate the parameters (ValueError naming the bad one)."""
        if not isinstance(self.protect_grip, bool):
            raise ValueError(f"protect_grip must be a bool, got {self.protect_grip!r}")
        check_number(self.release_confidence, "release_confidence", low=0.0, high=1.0)
        if self.opening is not None and (isinstance(self.opening, str) or not all(
                isinstance(a, str) for a in self.opening)):
            raise ValueError(f"opening must be a list of actuation names, got {self.opening!r}")

    def start(self, profile, adls, initial: dict | None = None,
              thresholds: dict | None = None) -> _PolicyRun:
        """The policy for ``profile`` over the fitted ``adls``; ``initial`` maps each ADL to
        its first-sub-task distribution (for the start actuation; None: no start
        actuation); ``thresholds`` the minimum confidence per layer (None: no threshold)."""
        if self.opening is None:
            opening = opening_actuations(profile)
        else:
            opening = tuple(self.opening)
            unknown = sorted(set(opening) - set(profile.actuations))
            if unknown:
                raise ValueError(f"opening actuations {unknown} are not in profile "
                                 f"{profile.name!r}")
        release = {a: release_subtasks(profile, a, opening) for a in adls}
        first = None
        if initial is not None:
            first = start_actuation(profile, {a: initial[a] for a in adls}, opening)[0]
        return _PolicyRun(self, profile.safe_actuation, frozenset(opening), release, first,
                          dict.fromkeys(LAYERS, 0.0) if thresholds is None else thresholds,
                          profile.rest_actuation)


class _PolicyRun:
    """The policy of one fit: a pure function of the frame's inputs (no stream state)."""

    def __init__(self, policy: ActuationPolicy, safe: str, opening: frozenset[str],
                 release: dict[str, frozenset[str]], first: str | None,
                 thresholds: dict[str, float], rest: str) -> None:
        self.protect = bool(policy.protect_grip)
        self.release_conf = float(policy.release_confidence)
        self.safe = safe
        self.opening = opening
        self.release = release
        self.first = first  # the start actuation (None: the safe one while warming up)
        self.thresholds = {k: float(thresholds[k]) for k in LAYERS}
        self.rest_actuation = rest

    def decide(self, frame: int, faults: list[str], force_state: str | None,
               timestamp_s: float | None, adl: str | None, subtask: str | None,
               last: str | None, confidences: dict[str, float], recall) -> Decision:
        """The frame's decision.

        Parameters
        ----------
        frame : int
            Index of the frame in its stream.
        faults : list of str
            Reasons the session found (``REASONS`` keys), extended here.
        force_state : str or None
            The checked force state (None: unknown).
        timestamp_s : float or None
            The checked timestamp.
        adl, subtask, last : str or None
            The tracked ADL, current and previous sub-task.
        confidences : dict
            ``"adl"``, ``"subtask"`` and ``"intent"`` confidences (0 for a layer without an
            answer).
        recall : callable
            ``recall(adl, subtask, force_state) -> (actuation, confidence)`` (layer 3).
        """
        if subtask is None and "warming_up" not in faults:
            faults.append("no_subtask")
        recalled, rec_conf = None, 0.0
        if subtask is not None and force_state is not None:
            recalled, rec_conf = recall(adl, subtask, force_state)
        confs = {**confidences, "recall": rec_conf}
        unsure: tuple[str, ...] = ()
        if recalled is not None:
            unsure = tuple(k for k in LAYERS if confs[k] < self.thresholds[k])
            if unsure and not faults:
                faults.append("low_confidence")
        safe = bool(faults) or recalled is None
        sent, why = self.send(recalled, safe, adl, subtask, force_state, confs["subtask"],
                              warming=faults == ["warming_up"])
        if why:
            faults.append(why)
            safe = True
        return Decision(
            frame=frame, actuation=sent, safe=safe, reason="+".join(faults), adl=adl,
            last_subtask=last, subtask=subtask, recalled_actuation=recalled,
            force_state=force_state, adl_confidence=confs["adl"],
            subtask_confidence=confs["subtask"], intent_confidence=confs["intent"],
            recall_confidence=confs["recall"],
            confidence=confs["adl"] * confs["subtask"] * confs["intent"] * confs["recall"],
            unsure=unsure, timestamp_s=timestamp_s)

    def rest(self, frame: int, force_state: str | None,
             timestamp_s: float | None) -> Decision:
        """The decision of a frame at rest between activities: the rest actuation."""
        return Decision(frame=frame, actuation=self.rest_actuation, safe=False,
                        force_state=force_state, timestamp_s=timestamp_s, resting=True)

    def send(self, recalled: str | None, safe: bool, adl: str | None, subtask: str | None,
             force_state: str | None, sub_conf: float,
             warming: bool = False) -> tuple[str, str]:
        """The actuation to send and a fail-safe reason ('' when not safe); ``warming``: the
        only fault is the warm-up (the start actuation may go)."""
        if safe or recalled is None:
            if warming and self.first is not None and force_state == "no_contact":
                return self.first, ""  # the hand already opens as the stream most likely begins
            return self.safe, ""
        if (self.protect and force_state in HELD_FORCE_STATES and recalled in self.opening
                and (subtask not in self.release.get(adl, ()) or sub_conf < self.release_conf)):
            return self.safe, "protect_grip"
        return recalled, ""
