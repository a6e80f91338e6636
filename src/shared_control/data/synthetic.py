"""The synthetic twin of the paper's dataset: EMG, accelerometer and force states for any profile.

:func:`generate` renders subjects performing every ADL of a profile in its habitual order, with
recurrent loops repeated a random number of times. The signals are physiologically motivated
rather than noise around class means:

- **EMG** (59 channels of a flexible array wrapped round the forearm, MAV frames in mV at 20 Hz):
  six muscle synergies (grip, open, pinch, wrist, pronate, supinate) and three postural
  components (brachioradialis, tonic wrist extensors / flexors), each a smooth map of Gaussian
  blobs over the electrode grid. A sub-task mixes the synergies with a time course (pre-shaping
  while approaching, grip from first contact, movement-locked bursts, rhythmic alternation of
  the rotators while twisting); the ADL adds a tonic gesture and the arm posture drives the
  postural components. Subjects differ in electrode shift, gains and recruitment; trials in
  timing, amplitude and arm position; the amplitude drifts up and the spectrum down with
  fatigue; MAV estimation noise and a noise floor complete it. During the last repetition of a
  loop the EMG carries a weak onset of the pattern of the sub-task that follows the loop.
- **Accelerometer** (3 axes, g, MAV frames): gravity through the forearm orientation of each
  sub-task's posture plus its movement (twisting oscillations about the forearm axis, sweeps,
  lifts, reaches, tilts, presses, fine strokes), per-subject style and sensor noise.
- **Force state** per frame, consistent with contact: ``no_contact`` while approaching,
  ``touch`` at first contact, ``gripping`` while holding, short ``slipping`` episodes.

``difficulty`` scales every nuisance (noise, subject and trial variation) and weakens the
last-repetition cue; its default 1.0 is calibrated so that the paper's baselines land near the
paper's accuracies (``docs/data.md``, ``benchmarks/calibrate_synthetic.py``).

Examples
--------
>>> from shared_control.data import default_profile
>>> from shared_control.data.synthetic import generate
>>> ds = generate(default_profile(), n_subjects=1, n_trials=2, adls=["open_jar"])
>>> [t.id for t in ds]
['S1/open_jar/0', 'S1/open_jar/1']
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from numbers import Integral
from pathlib import Path
from typing import Any

import numpy as np

from shared_control._numbers import check_number
from shared_control.data._dataset import Dataset, Trial
from shared_control.data._profile import Profile, default_profile
from shared_control.data._session import Session
from shared_control.data._synthetic_anatomy import N_SYNERGIES
from shared_control.data._synthetic_render import (
    FRAME_RATE_HZ,
    RAW_RATE_HZ,
    Nuisance,
    SegmentPlan,
    draw_subject,
    raw_signals,
    render_rest,
    render_trial,
    spatial_smoother,
)
from shared_control.data._synthetic_tasks import ADLModel, build_models, name_words
from shared_control.data._vocabulary import FORCE_STATES

__all__ = ["GENERATOR_VERSION", "HABIT_PERSONAL", "HABIT_SLIP", "REST_S", "UNBOUNDED_EXTRA_REPEATS",
           "generate", "generate_sessions"]

#: Bumped whenever the same arguments would give different signals.
GENERATOR_VERSION = "1.1"
#: A loop without ``max_repeats`` repeats at most ``min_repeats + UNBOUNDED_EXTRA_REPEATS`` times.
UNBOUNDED_EXTRA_REPEATS = 4
#: Strength of the last-repetition cue at ``difficulty = 1`` (fraction of a full activation).
CUE_STRENGTH = 0.6
#: Probability, per step outside the loops at difficulty 1, that the user slips from the habitual
#: order (a step left out, or done after the next one). Slips are not learnable.
HABIT_SLIP = 0.03
#: Probability, at difficulty 1, that a subject's personal habit (doing two fixed adjacent steps
#: of an ADL in the other order) shows in a trial; a per-user model can learn it.
HABIT_PERSONAL = 0.25
_MAX_RAW_BYTES = 4 * 2**30
_FORCE_NAMES = np.array(FORCE_STATES)


def _stream(seed: int, *key: int) -> np.random.Generator:
    # spawn keys are (kind, subject, ...): the stream of a trial never depends on which other
    # trials are generated
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=tuple(key)))


def _as_profile(profile: Any) -> Profile:
    if profile is None:
        return default_profile()
    if isinstance(profile, Profile):
        return profile
    if isinstance(profile, str | Path):
        return Profile.load(profile)
    raise ValueError(f"profile must be a Profile, a path or None, got {type(profile).__name__}")


def _loop_plan(
    profile: Profile, adl: str, model: ADLModel, rng: np.random.Generator
) -> list[SegmentPlan]:
    """The trial's segment sequence: habitual order with each loop repeated a random number of
    times, and the cue pattern for the segments of each loop's last repetition."""
    loops = profile.loops(adl)
    counts = {}
    for k, lp in enumerate(loops):
        hi = lp.max_repeats
        if hi is None:
            hi = lp.min_repeats + UNBOUNDED_EXTRA_REPEATS
        counts[k] = int(rng.integers(lp.min_repeats, hi + 1))
    names = list(profile.subtasks(adl))
    cue_of: dict[str, np.ndarray] = {}
    for k, lp in enumerate(loops):
        i0, i1 = names.index(lp.first), names.index(lp.last)

        def mix(name: str) -> np.ndarray:
            m = model.subtasks[name]
            return m.grip * m.grip_vec + m.motion_vec

        cur = np.mean([mix(s) for s in names[i0 : i1 + 1]], axis=0)
        cue = 0.3 * model.loop_cues[k]
        if i1 + 1 < len(names):
            cue = cue + np.clip(mix(names[i1 + 1]) - 0.5 * cur, 0.0, None)
        cue = cue / max(float(cue.max()), 1e-9)
        for s in names[i0 : i1 + 1]:
            cue_of[s] = cue
    plan = []
    for name, last in profile.habitual_segments(adl, counts):
        plan.append(SegmentPlan(name=name, last_rep=bool(last), cue_vec=cue_of.get(name)))
    return plan


def _movable(profile: Profile, adl: str) -> list[str]:
    """Sub-tasks that may leave the habitual order: outside every loop, not the first, and not
    right after a loop (whose last-repetition cue announces the step that follows it)."""
    names = list(profile.subtasks(adl))
    in_loop = set()
    after_loop = set()
    for lp in profile.loops(adl):
        i0, i1 = names.index(lp.first), names.index(lp.last)
        in_loop.update(names[i0 : i1 + 1])
        if i1 + 1 < len(names):
            after_loop.add(names[i1 + 1])
    return [n for n in names[1:] if n not in in_loop and n not in after_loop]


def _contact(profile: Profile, adl: str, name: str) -> object:
    return profile.subtask_spec(adl, name).hints.get("contact")


def _personal_habit(profile: Profile, adl: str, rng: np.random.Generator) -> tuple[str, str] | None:
    """A subject's fixed pair of adjacent movable steps, sometimes done the other way round."""
    names = list(profile.subtasks(adl))
    movable = set(_movable(profile, adl))
    c = [_contact(profile, adl, n) for n in names]
    pairs = [(names[i], names[i + 1]) for i in range(1, len(names) - 2)
             if names[i] in movable and names[i + 1] in movable
             and c[i - 1] == c[i] == c[i + 1] == c[i + 2]]
    if not pairs:
        return None
    return pairs[int(rng.integers(len(pairs)))]


def _habit_deviations(plan: list[SegmentPlan], movable: set[str], personal: tuple[str, str] | None,
                      contact: dict[str, object], d: float,
                      rng: np.random.Generator) -> list[SegmentPlan]:
    """Apply the user's departures from the habitual order to a trial's segment plan.

    Only runs of steps with one contact (hand on the object or not) change, so the contact
    sequence, and with it the force states, stays consistent: a step done after the next one
    (all four steps around the swap share their contact), or left out between two steps of its
    own contact.
    """
    plan = list(plan)
    p_personal = min(1.0, HABIT_PERSONAL * d)
    if personal is not None and rng.random() < p_personal:
        names = [p.name for p in plan]
        if personal[0] in names and personal[1] in names:
            i, j = names.index(personal[0]), names.index(personal[1])
            if j == i + 1:
                plan[i], plan[j] = plan[j], plan[i]
    p_slip = min(1.0, HABIT_SLIP * d)
    i = 1
    while i < len(plan):
        here = plan[i].name
        if here in movable and rng.random() < p_slip:
            same_next = (i + 2 < len(plan) and plan[i + 1].name in movable
                         and contact[plan[i - 1].name] == contact[here]
                         == contact[plan[i + 1].name] == contact[plan[i + 2].name])
            same_around = (i + 1 < len(plan) and contact[plan[i - 1].name] == contact[here]
                           == contact[plan[i + 1].name])
            if same_next and (rng.random() < 0.5 or not same_around):
                plan[i], plan[i + 1] = plan[i + 1], plan[i]  # done after the next step
                i += 2
                continue
            if same_around:
                del plan[i]  # left out
                continue
        i += 1
    return plan


def _raw_keys(raw_subset: Any, keys: list[tuple[str, str, int]]) -> set[tuple[str, str, int]]:
    if raw_subset is None:
        return set(keys)
    if isinstance(raw_subset, Integral) and not isinstance(raw_subset, bool):
        return set(keys[: check_number(raw_subset, "raw_subset", low=0, integer=True)])
    if isinstance(raw_subset, str | bytes) or not isinstance(raw_subset, Iterable):
        raise ValueError(
            "raw_subset must be None, a count or a list of (subject, adl, trial), "
            f"got {raw_subset!r}"
        )
    known = set(keys)
    out = set()
    for item in raw_subset:
        try:
            subject, adl, trial = item
            key = (str(subject), str(adl), int(trial))
        except (TypeError, ValueError):
            raise ValueError(
                f"raw_subset entries must be (subject, adl, trial), got {item!r}"
            ) from None
        if key not in known:
            raise ValueError(f"raw_subset entry {item!r} is not a generated trial")
        out.add(key)
    return out


def generate(
    profile: Profile | str | Path | None = None,
    n_subjects: int = 4,
    n_trials: int = 5,
    seed: int = 0,
    difficulty: float = 1.0,
    n_channels: int = 59,
    raw: bool = False,
    raw_subset: Any = None,
    *,
    adls: Sequence[str] | None = None,
    segment_frames: int = 100,
    trials: Sequence[int] | None = None,
) -> Dataset:
    """Generate the synthetic twin of the paper's dataset.

    Parameters
    ----------
    profile : Profile, path or None
        The user's profile; ``None`` uses the paper's (``default_profile()``).
    n_subjects : int, default 4
        Subjects ``"S1"`` .. ``"S<n>"``.
    n_trials : int, default 5
        Trials per (subject, ADL), numbered ``0 .. n_trials - 1``.
    seed : int, default 0
        Non-negative seed. Every subject and every (subject, ADL, trial) has its own random
        stream, so a subset (fewer subjects, trials or ADLs) gives identical trials.
    difficulty : float, default 1.0
        Scale of the nuisance variability (>= 0, at most 5): sensor and MAV noise, subject and
        trial variation, timing jitter; the last-repetition cue weakens as ``2 / (1 + d)``.
        0 gives noise-free, perfectly repeatable subjects; 1 is calibrated to the paper.
    n_channels : int, default 59
        EMG channels (1 .. 64) of the 16 x 4 forearm array.
    raw : bool, default False
        Also render the 1 kHz raw signals (``Trial.raw_emg`` in mV, ``Trial.raw_acc`` in g,
        ``raw_rate_hz = 1000``) with ``mav(raw, 1000)`` equal to the frames (EMG) or within the
        sensor noise (accelerometer).
    raw_subset : None, int or iterable of (subject, adl, trial), optional
        Which trials get raw signals when ``raw`` is True: all (None), the first ``k`` in dataset
        order, or the listed ones. A one-minute trial takes about 30 MB.
    adls : sequence of str, optional
        Only these ADLs of the profile (default: all, in profile order).
    segment_frames : int, default 100
        Nominal segment length in frames (the paper's 5 s window); each segment is jittered by
        up to +-20 % x difficulty and by the subject's speed.
    trials : sequence of int, optional
        Render only these trial numbers (each identical to the same trial of a larger
        ``n_trials``); default ``0 .. n_trials - 1``, and ``n_trials`` is then ignored.

    Returns
    -------
    Dataset
        Trials ordered by subject, ADL, trial; ``meta`` holds the generator settings.

    Raises
    ------
    ValueError
        For a bad argument (naming it), an unknown ADL, or a raw request above 4 GiB.
    """
    prof = _as_profile(profile)
    n_subjects = check_number(n_subjects, "n_subjects", low=1, high=1000, integer=True)
    n_trials = check_number(n_trials, "n_trials", low=1, high=1000, integer=True)
    seed = check_number(seed, "seed", low=0, integer=True)
    n_channels = check_number(n_channels, "n_channels", low=1, high=64, integer=True)
    segment_frames = check_number(segment_frames, "segment_frames", low=20, high=2000,
                                  integer=True)
    d = check_number(difficulty, "difficulty", low=0.0, high=5.0)
    if not isinstance(raw, bool | np.bool_):
        raise ValueError(f"raw must be a bool, got {raw!r}")
    if adls is None:
        adl_list = list(prof.adls)
    else:
        if isinstance(adls, str):
            adls = [adls]
        adl_list = list(adls)
        unknown = [a for a in adl_list if a not in prof.adls]
        if unknown or not adl_list:
            raise ValueError(
                f"adls must be ADLs of profile {prof.name!r}; unknown: {unknown} "
                f"(known: {', '.join(prof.adls)})"
            )
    if trials is None:
        trial_nos = list(range(n_trials))
    else:
        trial_nos = [check_number(t, "trials[]", low=0, high=100_000, integer=True)
                     for t in trials]
        if not trial_nos or len(set(trial_nos)) != len(trial_nos):
            raise ValueError(f"trials must be distinct trial numbers, got {list(trials)!r}")
    subjects = [f"S{i + 1}" for i in range(n_subjects)]
    keys = [(s, a, t) for s in subjects for a in adl_list for t in trial_nos]
    raw_keys = _raw_keys(raw_subset, keys) if raw else set()

    nz = Nuisance()
    models = build_models(prof)
    smoother = spatial_smoother(n_channels)
    cue_strength = CUE_STRENGTH * 2.0 / (1.0 + d)

    trials: list[Trial] = []
    raw_bytes = 0
    for si, subject in enumerate(subjects):
        params = draw_subject(_stream(seed, 1, si), si, n_channels, d, nz)
        for adl in adl_list:
            model = models[adl]
            subject_task = {}
            for name in model.subtasks:
                r = _stream(seed, 2, si, *name_words(adl, name))
                subject_task[name] = (
                    float(r.normal(0.0, nz.subject_task_posture_rad * d)),
                    float(r.normal(0.0, nz.subject_task_posture_rad * d)),
                    float(np.exp(r.normal(0.0, 0.1 * d))),
                    float(np.exp(r.normal(0.0, 0.05 * d))),
                    np.exp(r.normal(0.0, nz.subject_mix * d, N_SYNERGIES)),
                )
            movable = set(_movable(prof, adl))
            contact = {n: _contact(prof, adl, n) for n in prof.subtasks(adl)}
            personal = _personal_habit(prof, adl, _stream(seed, 6, si, *name_words(adl)))
            for ti in trial_nos:
                rng = _stream(seed, 3, si, *name_words(adl), ti)
                plan = _loop_plan(prof, adl, model, rng)
                plan = _habit_deviations(plan, movable, personal, contact, d,
                                         _stream(seed, 5, si, *name_words(adl), ti))
                out = render_trial(
                    rng, params, subject_task, model, plan, n_channels, segment_frames, d, nz,
                    smoother, cue_strength,
                )
                lengths = out["lengths"]
                raw_emg = raw_acc = None
                if (subject, adl, ti) in raw_keys:
                    raw_bytes += int(lengths.sum()) * 50 * (n_channels + 3) * 8
                    if raw_bytes > _MAX_RAW_BYTES:
                        raise ValueError(
                            "raw signals for this many trials exceed 4 GiB; pass raw_subset "
                            "(a count or a list of (subject, adl, trial))"
                        )
                    raw_emg, raw_acc = raw_signals(
                        _stream(seed, 4, si, *name_words(adl), ti), out, out["emg"]
                    )
                seg_idx = np.repeat(np.arange(len(plan)), lengths)
                trials.append(
                    Trial(
                        subject=subject,
                        adl=adl,
                        trial=ti,
                        emg=out["emg"],
                        acc=out["acc"],
                        subtask=np.repeat(np.array([p.name for p in plan]), lengths),
                        segment=seg_idx,
                        force_state=_FORCE_NAMES[out["force"]],
                        last_rep=np.repeat(np.array([p.last_rep for p in plan]), lengths),
                        frame_rate_hz=FRAME_RATE_HZ,
                        raw_emg=raw_emg,
                        raw_acc=raw_acc,
                        raw_rate_hz=RAW_RATE_HZ if raw_emg is not None else None,
                    )
                )
    meta = {
        "source": "synthetic",
        "generator": "shared_control.data.synthetic",
        "version": GENERATOR_VERSION,
        "seed": seed,
        "difficulty": d,
        "n_subjects": n_subjects,
        "n_trials": len(trial_nos),
        "trials": trial_nos,
        "n_channels": n_channels,
        "segment_frames": segment_frames,
        "adls": adl_list,
        "profile": prof.name,
        "raw": bool(raw),
    }
    return Dataset(trials, profile=prof, meta=meta)


#: Rest between two activities of a session, uniform in this range (s); the session also
#: starts and ends with a rest of the same length.
REST_S = (4.0, 10.0)
#: Time over which the arm settles into rest after an activity, and leaves it for the next (s).
_BLEND_S = (1.0, 0.4)


def _blend(rest: np.ndarray, before: np.ndarray | None, after: np.ndarray | None,
           n_out: int, n_in: int) -> np.ndarray:
    """Join a rest to its neighbours: a smooth cross-fade from the frame before it and into
    the frame after it, so the signals do not jump at an activity's edge."""
    out = rest.copy()
    n = len(out)
    if before is not None and n_out:
        w = np.clip(1.0 - (np.arange(n) + 0.5) / n_out, 0.0, 1.0)
        w = w * w * (3.0 - 2.0 * w)
        out = w[:, None] * before[None, :] + (1.0 - w[:, None]) * out
    if after is not None and n_in:
        w = np.clip(1.0 - (n - 0.5 - np.arange(n)) / n_in, 0.0, 1.0)
        w = w * w * (3.0 - 2.0 * w)
        out = w[:, None] * after[None, :] + (1.0 - w[:, None]) * out
    return out


def generate_sessions(
    profile: Profile | str | Path | None = None,
    n_subjects: int = 4,
    n_sessions: int = 5,
    seed: int = 0,
    difficulty: float = 1.0,
    n_channels: int = 59,
    *,
    first_trial: int = 0,
    adls: Sequence[str] | None = None,
    rest_s: tuple[float, float] = REST_S,
    segment_frames: int = 100,
) -> list[Session]:
    """Continuous sessions of the twin: each user does every ADL once, in a random order, with
    rest and idle movement between activities, without a break in the stream.

    Session ``k`` of a subject is made of trial ``first_trial + k`` of each ADL (the same
    frames :func:`generate` gives for that trial, so a controller fitted on trials
    ``0 .. first_trial - 1`` of :func:`generate` has seen none of them), in an order drawn for
    the session. Before, between and after the activities the user rests
    (:func:`~shared_control.data._synthetic_render.render_rest`: forearm on the table, empty
    hand, idle movements) for a time drawn uniformly from ``rest_s``; the signals cross-fade
    over 1 s out of an activity and 0.4 s into the next one.

    Parameters
    ----------
    profile, n_subjects, seed, difficulty, n_channels, adls, segment_frames
        As for :func:`generate`.
    n_sessions : int, default 5
        Sessions per subject.
    first_trial : int, default 0
        Trial number of the activities of session 0.
    rest_s : (float, float), default :data:`REST_S`
        Range of every rest, s (``0 < low <= high <= 600``).

    Returns
    -------
    list of Session
        Ordered by subject, then session.

    Raises
    ------
    ValueError
        For a bad argument (naming it).
    """
    prof = _as_profile(profile)
    n_subjects = check_number(n_subjects, "n_subjects", low=1, high=1000, integer=True)
    n_sessions = check_number(n_sessions, "n_sessions", low=1, high=1000, integer=True)
    first_trial = check_number(first_trial, "first_trial", low=0, high=100_000, integer=True)
    seed = check_number(seed, "seed", low=0, integer=True)
    d = check_number(difficulty, "difficulty", low=0.0, high=5.0)
    try:
        lo, hi = (float(x) for x in rest_s)
    except (TypeError, ValueError):
        raise ValueError(f"rest_s must be (low, high) in seconds, got {rest_s!r}") from None
    if not (0.0 < lo <= hi <= 600.0):
        raise ValueError(f"rest_s must satisfy 0 < low <= high <= 600 s, got {rest_s!r}")
    data = generate(prof, n_subjects=n_subjects, seed=seed, difficulty=d,
                    n_channels=n_channels, adls=adls, segment_frames=segment_frames,
                    trials=range(first_trial, first_trial + n_sessions))
    by_key = {(str(t.subject), t.adl, int(t.trial)): t for t in data.trials}
    adl_list = list(data.meta["adls"])
    nz = Nuisance()
    smoother = spatial_smoother(n_channels)
    n_out, n_in = (round(x * FRAME_RATE_HZ) for x in _BLEND_S)
    sessions = []
    for si in range(n_subjects):
        subject = f"S{si + 1}"
        params = draw_subject(_stream(seed, 1, si), si, n_channels, d, nz)
        for k in range(n_sessions):
            rng = _stream(seed, 7, si, k)
            order = [adl_list[i] for i in rng.permutation(len(adl_list))]
            acts = [by_key[(subject, a, first_trial + k)] for a in order]
            parts: list[tuple[Trial | None, dict]] = []
            for j in range(len(acts) + 1):
                n_rest = max(1, round(float(rng.uniform(lo, hi)) * FRAME_RATE_HZ))
                rest = render_rest(_stream(seed, 8, si, k, j), params, n_rest, n_channels, d,
                                   nz, smoother)
                before = acts[j - 1] if j > 0 else None
                after = acts[j] if j < len(acts) else None
                for key in ("emg", "acc"):
                    rest[key] = _blend(
                        rest[key], None if before is None else getattr(before, key)[-1],
                        None if after is None else getattr(after, key)[0], n_out, n_in)
                parts.append((None, rest))
                if after is not None:
                    parts.append((after, {}))
            emg, acc, fs, adl, sub, seg, act = [], [], [], [], [], [], []
            seg0, a_k = 0, 0
            for trial, rest in parts:
                if trial is None:
                    n = len(rest["emg"])
                    emg.append(rest["emg"])
                    acc.append(rest["acc"])
                    fs.append(np.full(n, FORCE_STATES[0]))
                    adl.append(np.full(n, ""))
                    sub.append(np.full(n, ""))
                    seg.append(np.full(n, seg0))
                    act.append(np.full(n, -1))
                    seg0 += 1
                    continue
                n = len(trial.subtask)
                emg.append(trial.emg)
                acc.append(trial.acc)
                fs.append(np.asarray(trial.force_state).astype(str))
                adl.append(np.full(n, trial.adl))
                sub.append(np.asarray(trial.subtask).astype(str))
                g = np.asarray(trial.segment, dtype=np.int64)
                seg.append(seg0 + g - g[0])
                seg0 += int(g[-1] - g[0]) + 1
                act.append(np.full(n, a_k))
                a_k += 1
            sessions.append(Session(
                subject=subject, session=k, emg=np.concatenate(emg), acc=np.concatenate(acc),
                force_state=np.concatenate(fs).astype(str),
                adl=np.concatenate(adl).astype(str), subtask=np.concatenate(sub).astype(str),
                segment=np.concatenate(seg), activity=np.concatenate(act),
                activities=tuple(acts), frame_rate_hz=FRAME_RATE_HZ))
    return sessions
