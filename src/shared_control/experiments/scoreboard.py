"""The scoreboard: what a user of the hand gets over continuous sessions, in closed loop.

Protocol (``docs/benchmarks.md``, "The scoreboard"):

1. **Fit.** Each user's controller is fitted on that user's trials ``0 .. n_train - 1`` of
   every ADL of the twin (:func:`~shared_control.data.synthetic.generate`).
2. **Sessions.** The user then does ``n_sessions`` continuous sessions
   (:func:`~shared_control.data.synthetic.generate_sessions`, trials ``n_train ..``): every
   ADL once, in a random order, with rest and idle movement before, between and after them.
   A controller session streams the whole of it with no reset, and has to find where each
   activity starts. The truth at rest is the profile's ``rest_actuation``.
3. **Closed loop** (the headline). The force state comes from the simulated hand executing the
   controller's own actuations: each activity is played in MuJoCo
   (:func:`~shared_control.sim.run_episode`, the same controller session continued, a
   placement seed per activity); rest frames are streamed with the empty hand
   (``no_contact``). Per episode: strict success (every carry stretch held to its end and the
   object placed, :class:`~shared_control.sim.EpisodeResult` ``strict_success``), the
   lenient success of earlier figures, and drops; the oracle (the profile's actuation for the
   true sub-task and the simulated force) plays the same activities with the same seeds.
4. **Recorded force** (second): the same sessions replayed with the force state recorded in
   the twin, and every activity replayed alone from a reset (the paper's protocol).

Intervals: 95 % Wilson intervals for success rates; for per-frame figures a bootstrap over
sessions (frames of one session are not independent), 2,000 resamples, seeded.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from joblib import Parallel, delayed

from shared_control._numbers import check_number
from shared_control.control import SharedController, replay
from shared_control.data import FORCE_STATES, Session, default_profile
from shared_control.data.synthetic import generate, generate_sessions
from shared_control.experiments._metric_inputs import DecisionStream, TrialTruth
from shared_control.experiments.metrics import TrialMetrics, evaluate, summarize
from shared_control.sim import ENV_ID, OracleController, run_episode

__all__ = ["closed_loop_session", "replay_session", "run", "user_data", "wilson"]

_NO_CONTACT = FORCE_STATES[0]


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a rate ``k / n`` (``(nan, nan)`` for ``n = 0``)."""
    if n <= 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def _bootstrap(parts: Sequence[tuple[float, float]], *, n_boot: int = 2000,
               seed: int = 0) -> tuple[float, float]:
    """95 % interval of ``sum(num) / sum(den)`` resampling the parts (sessions) with
    replacement."""
    if not parts:
        return (float("nan"), float("nan"))
    num = np.array([p[0] for p in parts], dtype=float)
    den = np.array([p[1] for p in parts], dtype=float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(parts), (n_boot, len(parts)))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = num[idx].sum(axis=1) / den[idx].sum(axis=1)
    r = r[np.isfinite(r)]
    if not len(r):
        return (float("nan"), float("nan"))
    lo, hi = np.percentile(r, [2.5, 97.5])
    return (float(lo), float(hi))


def _row(d: Any) -> tuple:
    """(actuation, safe, reason, adl, subtask, recalled) of a controller Decision or of a
    closed-loop FrameDecision (whose ``raw`` is the controller's Decision)."""
    raw = getattr(d, "raw", d)
    if raw is None:  # the controller raised: the loop drove its safe actuation
        return (d.actuation, False, "", None, None, None)
    return (d.actuation, bool(getattr(raw, "safe", False)), str(getattr(raw, "reason", "") or ""),
            getattr(raw, "adl", None), getattr(raw, "subtask", None),
            getattr(raw, "recalled_actuation", None))


def _stream(rows: Sequence[Any]) -> DecisionStream:
    cols = list(zip(*(_row(d) for d in rows), strict=True))
    return DecisionStream(actuation=cols[0], safe=cols[1], reason=cols[2], adl=cols[3],
                          subtask=cols[4], recalled=cols[5])


def replay_session(controller, session: Session) -> list[Any]:
    """Stream a whole session through a new controller session (recorded force state, frame
    timestamps = index / rate), with no reset. Returns one Decision per frame."""
    run = controller.session()
    period = 1.0 / session.frame_rate_hz
    return [run.step(session.emg[i], session.acc[i], str(session.force_state[i]),
                     timestamp_s=i * period) for i in range(session.n_frames)]


class _Continuing:
    """A controller session stepped by the episode runner as it is: no reset between
    activities (the runner resets only drivers that have ``reset``)."""

    def __init__(self, run) -> None:
        self._run = run

    def step(self, emg, acc, force_state):
        return self._run.step(emg, acc, force_state)


def _episode_seed(subject: str, session: int, k: int, base: int) -> int:
    return int(base) * 100_003 + int(subject.lstrip("S") or 0) * 1009 + session * 17 + k


def closed_loop_session(env, controller, session: Session, profile, *, seed: int = 0,
                        oracle: bool = True) -> dict[str, Any]:
    """Play a whole session in closed loop with one controller session (no reset).

    Parameters
    ----------
    env : gymnasium.Env
        ``gymnasium.make(shared_control.sim.ENV_ID)``.
    controller : SharedController
        Fitted.
    session : Session
    profile : Profile
    seed : int
        Base of the placement seeds (one per activity, the same for the oracle).
    oracle : bool
        Also play every activity with the oracle.

    Returns
    -------
    dict
        ``metrics`` (:class:`~shared_control.experiments.metrics.TrialMetrics` of the whole
        session against the simulated force state), ``episodes`` (one dict per activity:
        ``adl``, ``seed``, ``strict_success``, ``success``, ``drops``, ``n_frames``,
        ``played_frames`` and the oracle's ``oracle_strict_success``, ``oracle_success``,
        ``oracle_drops``), ``sim_wall_s``, ``n_stepped`` (frames the one controller session
        stepped: the whole session).
    """
    run = controller.session()
    driver = _Continuing(run)
    n = session.n_frames
    rows: list[Any] = [None] * n
    force = [_NO_CONTACT] * n
    spans = session.spans()
    starts = {s: (k, e) for k, (s, e) in enumerate(spans)}
    episodes = []
    wall = 0.0
    f = 0
    while f < n:
        if f not in starts:  # at rest: the empty hand
            rows[f] = run.step(session.emg[f], session.acc[f], _NO_CONTACT)
            f += 1
            continue
        k, stop = starts[f]
        trial = session.activities[k]
        ep_seed = _episode_seed(session.subject, session.session, k, seed)
        got: list[tuple[Any, Any]] = []
        res = run_episode(env, driver, trial, profile=profile, seed=ep_seed,
                          on_frame=lambda i, loop, d, truth, got=got: got.append((d, truth)))
        wall += res.wall_time_s
        for i, (d, truth) in enumerate(got):
            rows[f + i] = d
            force[f + i] = truth.force_state
        # An episode that ended early (the object fell off the table): the user goes on with
        # an empty hand to the end of the activity.
        for j in range(f + len(got), stop):
            rows[j] = run.step(session.emg[j], session.acc[j], _NO_CONTACT)
        ep = {"adl": trial.adl, "trial": int(trial.trial), "seed": ep_seed,
              "strict_success": bool(res.strict_success), "success": bool(res.success),
              "drops": int(res.drops), "n_frames": stop - f, "played_frames": len(got)}
        if oracle:
            o = run_episode(env, OracleController(profile, trial), trial, profile=profile,
                            seed=ep_seed)
            wall += o.wall_time_s
            ep |= {"oracle_strict_success": bool(o.strict_success),
                   "oracle_success": bool(o.success), "oracle_drops": int(o.drops)}
        episodes.append(ep)
        f = stop
    truth = TrialTruth.from_session(session, force_state=force)
    return {"metrics": evaluate(_stream(rows), truth, profile), "episodes": episodes,
            "sim_wall_s": wall, "n_stepped": run.n_frames}


def user_data(profile, subject: str, *, seed: int, difficulty: float, n_subjects: int,
              n_train: int = 4, n_sessions: int = 5):
    """One user's data of the protocol: ``(train, sessions)``, the training trials
    ``0 .. n_train - 1`` of every ADL (a Dataset) and the user's continuous sessions (trials
    ``n_train ..``)."""
    train = generate(profile, n_subjects=n_subjects, seed=seed, difficulty=difficulty,
                     trials=range(n_train)).select(subject=subject)
    sessions = [s for s in generate_sessions(profile, n_subjects=n_subjects,
                                             n_sessions=n_sessions, seed=seed,
                                             difficulty=difficulty, first_trial=n_train)
                if s.subject == subject]
    return train, sessions


def _subject(profile, subject: str, *, seed: int, difficulty: float, n_subjects: int,
             n_train: int, n_sessions: int, params: dict, closed_loop: bool,
             max_sessions_closed: int | None) -> dict[str, Any]:
    """Fit one user's controller and run all of that user's sessions (one worker)."""
    t0 = time.perf_counter()
    train, sessions = user_data(profile, subject, seed=seed, difficulty=difficulty,
                                n_subjects=n_subjects, n_train=n_train, n_sessions=n_sessions)
    ctrl = SharedController(profile, **params).fit(train)
    fit_s = time.perf_counter() - t0
    out: dict[str, Any] = {"subject": subject, "fit_s": fit_s, "continuous": [], "reset": [],
                           "closed": [], "episodes": []}
    t1 = time.perf_counter()
    for s in sessions:
        out["continuous"].append(evaluate(_stream(replay_session(ctrl, s)),
                                          TrialTruth.from_session(s), profile))
        for trial in s.activities:
            out["reset"].append(evaluate(list(replay(ctrl, trial)),
                                         TrialTruth.from_trial(trial), profile))
    out["replay_s"] = time.perf_counter() - t1
    if closed_loop:
        env = gymnasium.make(ENV_ID)
        t2 = time.perf_counter()
        try:
            for s in sessions[:max_sessions_closed]:
                r = closed_loop_session(env, ctrl, s, profile, seed=seed)
                out["closed"].append(r["metrics"])
                out["episodes"].extend(ep | {"subject": subject, "session": s.session}
                                       for ep in r["episodes"])
        finally:
            env.close()
        out["closed_s"] = time.perf_counter() - t2
    return out


def _pooled(parts: list[TrialMetrics]) -> dict[str, Any]:
    s = summarize(parts)
    s["accuracy_ci95"] = _bootstrap([(m.n_correct, m.n_frames) for m in parts])
    return s


def run(
    *,
    profile=None,
    seed: int = 1,
    difficulty: float = 1.0,
    n_subjects: int = 4,
    n_train: int = 4,
    n_sessions: int = 5,
    controller_params: dict | None = None,
    closed_loop: bool = True,
    max_sessions_closed: int | None = None,
    n_jobs: int = 1,
) -> dict[str, Any]:
    """Run the scoreboard (see the module docstring) and pool its figures.

    Parameters
    ----------
    profile : Profile, optional
        Default: the paper's.
    seed : int
        Twin seed (defaults are chosen on seed 0 only; report on others).
    difficulty : float
        Twin difficulty.
    n_subjects, n_train, n_sessions : int
        Users; training trials per ADL; continuous sessions per user.
    controller_params : dict, optional
        ``SharedController`` parameters (default: its defaults, ``random_state=0``).
    closed_loop : bool
        Play the sessions in the simulated hand.
    max_sessions_closed : int, optional
        Play only the first sessions of each user in closed loop.
    n_jobs : int
        Users fitted and played in parallel.

    Returns
    -------
    dict
        JSON-ready figures (``closed_loop``, ``recorded_force``, ``reset``, ``episodes``,
        ``protocol``, ``timings_s``) and ``per_subject``.
    """
    profile = profile or default_profile()
    seed = check_number(seed, "seed", low=0, integer=True)
    n_subjects = check_number(n_subjects, "n_subjects", low=1, integer=True)
    params = {"random_state": 0} | dict(controller_params or {})
    t0 = time.perf_counter()
    names = [f"S{i + 1}" for i in range(n_subjects)]
    parts = Parallel(n_jobs=n_jobs)(
        delayed(_subject)(profile, s, seed=seed, difficulty=difficulty,
                          n_subjects=n_subjects, n_train=n_train, n_sessions=n_sessions,
                          params=params, closed_loop=closed_loop,
                          max_sessions_closed=max_sessions_closed) for s in names)
    cont = [m for p in parts for m in p["continuous"]]
    reset = [m for p in parts for m in p["reset"]]
    closed = [m for p in parts for m in p["closed"]]
    eps = [e for p in parts for e in p["episodes"]]
    out: dict[str, Any] = {
        "protocol": {"seed": seed, "difficulty": difficulty, "n_subjects": n_subjects,
                     "n_train_trials": n_train, "n_sessions": n_sessions,
                     "controller": {k: repr(v) for k, v in params.items()},
                     "rest_actuation": profile.rest_actuation,
                     "max_sessions_closed": max_sessions_closed},
        "recorded_force": {"continuous": _pooled(cont), "reset": _pooled(reset)},
    }
    if closed_loop:
        hours = sum(m.duration_s for m in closed) / 3600.0
        n = len(eps)
        cl: dict[str, Any] = _pooled(closed) | {"episodes": n, "hours": hours}
        for who, pre in (("controller", ""), ("oracle", "oracle_")):
            k = sum(e[f"{pre}strict_success"] for e in eps)
            drops = sum(e[f"{pre}drops"] for e in eps)
            cl[who] = {"strict_success": k / n if n else float("nan"),
                       "strict_success_ci95": wilson(k, n),
                       "success": sum(e[f"{pre}success"] for e in eps) / n if n else
                       float("nan"),
                       "drops": drops, "drops_per_hour": drops / hours if hours else
                       float("nan"),
                       "episodes_with_drops": sum(e[f"{pre}drops"] > 0 for e in eps)}
        per_adl = {}
        for adl in dict.fromkeys(e["adl"] for e in eps):
            mine = [e for e in eps if e["adl"] == adl]
            per_adl[adl] = {"episodes": len(mine),
                            "strict_success": np.mean([e["strict_success"] for e in mine]),
                            "oracle_strict_success": np.mean([e["oracle_strict_success"]
                                                              for e in mine]),
                            "drops": sum(e["drops"] for e in mine),
                            "oracle_drops": sum(e["oracle_drops"] for e in mine)}
        cl["per_adl"] = per_adl
        out["closed_loop"] = cl
        out["episodes"] = eps
    out["per_subject"] = {
        p["subject"]: {"continuous_acc": summarize(p["continuous"])["accuracy"],
                       "reset_acc": summarize(p["reset"])["accuracy"],
                       "closed_loop_acc": summarize(p["closed"])["accuracy"]
                       if p["closed"] else None,
                       "fit_s": p["fit_s"]} for p in parts}
    out["timings_s"] = {"wall": time.perf_counter() - t0,
                        "fit": sum(p["fit_s"] for p in parts),
                        "replay": sum(p["replay_s"] for p in parts),
                        "closed_loop": sum(p.get("closed_s", 0.0) for p in parts)}
    return out
