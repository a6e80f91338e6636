"""Closed-loop simulation: the shared controller drives the MuJoCo Shadow hand.

Signature (used by the report)::

    result = run(dataset, profile, dim=10_000, random_state=0)
    plot(result, "closed_loop.png")

``run(dataset, profile, controller=None, *, dim=2048, random_state=0, subject=None, seed=0,
max_frames=None, n_kernels=1000, trace_every=10)`` (or ``run(controller, dataset, profile)``):

1. **Split.** One subject (``subject``, default the first) is the user. Its last trial of every
   ADL is held out and played; a :class:`~shared_control.control.SharedController` is fitted
   once on that subject's other trials (all ADLs together), as the paper fits per user. If the
   subject has a single trial of some ADL, the other subjects' trials of that ADL are added.
2. **Play.** Each held-out trial is played twice in closed loop
   (:func:`shared_control.sim.closed_loop.run_episode`): by the **oracle** (replays the
   profile's actuation for every frame's true sub-task and the simulated force state) and by
   the **controller** (fed the trial's recorded EMG and accelerometer frames plus the simulated
   force state). The trial's true sub-tasks move the user's arm in both.
3. **Cap.** Only the frames up to the end of the segment after the trial's first lifting
   segment are played (:func:`~shared_control.sim.closed_loop.episode_frames`), at most
   ``max_frames``: the grasp and lift are at the start of each trial; the rest (untwisting,
   combing...) adds minutes of simulation and no grasp outcome.

A grasp succeeds when the object stays held up (base more than 3 cm above the table, touching
only the hand) for at least 1 s. The result is a JSON-serialisable dict with, per ADL, both
successes, the controller's actuation agreement with the oracle, its fail-safe decisions by
reason and a subsampled decision trace; ``notes`` explains the numbers. The paper shows the
simulated grips (Fig. 6a) but reports no closed-loop figures, so ``paper`` only says so.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from shared_control.data import FORCE_STATES

__all__ = ["plot", "run"]

#: Frames a controller without a ``warmup_frames`` setting needs before its first decision (one
#: 5 s window at 20 Hz).
_WARMUP_FRAMES = 100


def _warmup(controller) -> int:
    w = getattr(controller, "warmup_frames", None)
    if w is None:
        w = getattr(controller, "window_frames", _WARMUP_FRAMES)
    return int(w)


def _split(dataset, subject):
    """(train, test, subject): the subject's last trial per ADL is the test set."""
    trials = list(dataset.trials)
    subjects = list(dict.fromkeys(str(t.subject) for t in trials))
    if not subjects:
        raise ValueError("closed_loop.run: the dataset has no trials")
    if subject is None:
        subject = sorted(subjects)[0]
    subject = str(subject)
    if subject not in subjects:
        raise ValueError(f"closed_loop.run: subject {subject!r} not in the dataset "
                         f"(subjects: {', '.join(subjects)})")
    test, train = [], []
    for adl in dict.fromkeys(t.adl for t in trials):
        own = sorted((t for t in trials if t.adl == adl and str(t.subject) == subject),
                     key=lambda t: int(t.trial))
        if not own:
            continue
        test.append(own[-1])
        rest = own[:-1]
        if not rest:  # a single trial of this ADL: borrow the other subjects' trials
            rest = [t for t in trials if t.adl == adl and str(t.subject) != subject]
        train.extend(rest)
    return train, test, subject


def _fit_controller(train, profile, dim, random_state, n_kernels):
    from shared_control.control import SharedController
    from shared_control.data import Dataset

    ctrl = SharedController(profile, dim=dim, n_kernels=n_kernels, random_state=random_state)
    ctrl.fit(Dataset(train, profile=profile))
    if hasattr(ctrl, "precompute_recall"):
        ctrl.precompute_recall()
    return ctrl


def _truth(profile, adl, sub, fs):
    try:
        return profile.actuation(adl, sub, fs)
    except Exception:  # an unknown label: no ground truth for that frame
        return None


def _safe_reasons(trace) -> Counter:
    """Fail-safe decisions of an episode by reason (a frame may carry several reasons)."""
    out: Counter = Counter()
    for row in trace:
        fault = row["fault"]
        if fault.startswith("safe: "):
            for r in fault[len("safe: "):].split("+"):
                out[r or "unspecified"] += 1
        elif fault:
            out["controller_fault"] += 1
    return out


def _agreement(trace, profile, adl, start=0):
    """Share of frames (from ``start``) whose actuation equals the profile's for the true
    sub-task and the force state of that frame, or None without any such frame."""
    hits = n = 0
    for row in trace[start:]:
        t = _truth(profile, adl, row["true_subtask"], row["force_state"])
        if t is not None:
            n += 1
            hits += t == row["actuation"]
    return round(hits / n, 4) if n else None


def _compact_trace(trace, profile, adl, every):
    """Every ``every``-th frame, plus every frame where the controller's actuation changes."""
    rows = []
    prev = None
    for row in trace:
        change = row["actuation"] != prev
        prev = row["actuation"]
        if row["frame"] % every and not change:
            continue
        rows.append({
            "frame": row["frame"],
            "time_s": round(row["time_s"], 2),
            "true_subtask": row["true_subtask"],
            "subtask": row["subtask"],
            "force_state": row["force_state"],
            "actuation": row["actuation"],
            "oracle_actuation": _truth(profile, adl, row["true_subtask"], row["force_state"]),
            "safe_reason": row["fault"][len("safe: "):] if row["fault"].startswith("safe: ")
            else row["fault"],
            "object_height_cm": round(100 * row["object_height_m"], 1),
        })
    return rows


def run(
    dataset_or_controller,
    dataset_or_profile=None,
    profile=None,
    *,
    controller=None,
    dim: int = 2048,
    random_state: int = 0,
    subject: str | None = None,
    seed: int = 0,
    max_frames: int | None = None,
    n_kernels: int = 1000,
    trace_every: int = 10,
    keep_traces: bool = True,
) -> dict[str, Any]:
    """Closed-loop episodes per ADL, with the oracle and with the controller.

    Parameters
    ----------
    dataset_or_controller, dataset_or_profile, profile
        Either ``(dataset, profile)`` or ``(controller, dataset, profile)``.
    controller : object, optional
        A fitted controller (``step(emg, acc, force_state)`` -> ``.actuation``). Without one,
        a ``SharedController`` is fitted on the user's trials that are not played.
    dim : int
        Hypervector dimension of the fitted controller (bits).
    random_state : int
        Seed of the fitted controller.
    subject : str, optional
        The user whose trials are played (default: the first subject, sorted).
    seed : int
        Seed of the object placement of every episode.
    max_frames : int, optional
        Upper bound on the frames played per trial (50 ms each), on top of the automatic cap
        (the segment after the first lift).
    n_kernels : int
        ROCKET kernels of the fitted controller's sub-task classifier.
    trace_every : int
        Subsampling of the decision trace kept per ADL (frames).
    keep_traces : bool
        Keep the full per-frame trace of one ADL's episodes (for :func:`plot`).

    Returns
    -------
    dict
        ``per_adl`` (per ADL: ``success`` (the controller's, or the oracle's without one),
        ``oracle_success``, ``controller_success``, lifted times, ``actuation_agreement`` of
        the controller with the oracle, fail-safe counts and reasons, ``decision_trace``),
        ``success_rate``, ``episodes`` (summaries; the plotted ones with their trace),
        ``notes``, ``timings_s``, ``sim_speed``, ``protocol``, ``controller``, ``fit_error``
        and ``paper``.
    """
    from shared_control.sim import ShadowHandADLEnv
    from shared_control.sim._env import LIFT_HEIGHT_M
    from shared_control.sim.closed_loop import (
        HOLD_S,
        LIFT_M,
        ReplayController,
        episode_frames,
        run_episode,
    )

    t_start = time.perf_counter()
    if hasattr(dataset_or_controller, "step"):
        controller, dataset, profile = dataset_or_controller, dataset_or_profile, profile
    else:
        dataset = dataset_or_controller
        profile = dataset_or_profile if dataset_or_profile is not None else profile
    if profile is None:
        profile = getattr(dataset, "profile", None)
    if dataset is None or profile is None:
        raise ValueError("closed_loop.run needs a dataset and a profile")
    if max_frames is not None and max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames!r}")
    if trace_every < 1:
        raise ValueError(f"trace_every must be >= 1, got {trace_every!r}")

    train, test, subject = _split(dataset, subject)
    controller_name = type(controller).__name__ if controller is not None else None
    fit_error = None
    fit_s = 0.0
    if controller is None:
        if train:
            t0 = time.perf_counter()
            try:
                controller = _fit_controller(train, profile, dim, random_state, n_kernels)
                controller_name = (f"SharedController(dim={dim}, n_kernels={n_kernels}) fitted "
                                   f"on {len(train)} trials of {subject}")
            except Exception as exc:  # report the failure, still run the oracle
                fit_error = f"{type(exc).__name__}: {exc}"
            fit_s = time.perf_counter() - t0
        else:
            fit_error = "no trials left to fit a controller"

    warmup = _warmup(controller) if controller is not None else _WARMUP_FRAMES
    env = ShadowHandADLEnv()
    episodes: list[dict[str, Any]] = []
    full: dict[tuple[str, str], list] = {}
    per_adl: dict[str, dict[str, Any]] = {}
    sim_s = wall_s = 0.0
    try:
        for trial in test:
            adl = trial.adl
            n = episode_frames(profile, adl, trial.subtask)
            if max_frames is not None:
                n = min(n, int(max_frames))
            row: dict[str, Any] = {"subject": str(trial.subject), "trial": int(trial.trial),
                                   "n_frames": n, "trial_frames": len(trial.subtask)}
            runs = [("oracle", ReplayController.from_trial(trial, profile))]
            if controller is not None:
                runs.append(("controller", controller))
            for who, ctrl in runs:
                res = run_episode(env, ctrl, trial, profile=profile, seed=seed, max_frames=n)
                sim_s += res.sim_time_s
                wall_s += res.wall_time_s
                ep = res.to_dict(with_trace=False)
                ep.update(driver=who, subject=str(trial.subject), trial=int(trial.trial))
                episodes.append(ep)
                full[(adl, who)] = res.trace
                row["object"] = res.object
                row[f"{who}_success"] = bool(res.success)
                row[f"{who}_max_lifted_s"] = res.max_lifted_s
                row[f"{who}_max_height_cm"] = round(100 * res.max_height_m, 1)
                if who == "controller":
                    reasons = _safe_reasons(res.trace)
                    n_safe = sum(1 for r in res.trace if r["fault"])
                    row.update(
                        actuation_agreement=_agreement(res.trace, profile, adl),
                        actuation_agreement_after_warmup=_agreement(
                            res.trace, profile, adl, start=warmup),
                        n_safe=n_safe,
                        safe_share=round(n_safe / max(1, res.n_frames), 4),
                        safe_reasons=dict(reasons.most_common()),
                        decision_trace=_compact_trace(res.trace, profile, adl, trace_every),
                    )
            row["success"] = row.get("controller_success", row["oracle_success"])
            per_adl[adl] = row
    finally:
        env.close()

    # The plot shows one ADL in full: the first one the oracle lifted.
    plotted = next((a for a, r in per_adl.items() if r["oracle_success"]),
                   next(iter(per_adl), None))
    if keep_traces and plotted is not None:
        for ep in episodes:
            if ep["adl"] == plotted:
                ep["trace"] = full[(plotted, ep["driver"])]

    success_rate = {}
    for who in ("oracle", "controller"):
        vals = [r[f"{who}_success"] for r in per_adl.values() if f"{who}_success" in r]
        if vals:
            success_rate[who] = round(float(np.mean(vals)), 4)
    agree = [r["actuation_agreement"] for r in per_adl.values()
             if r.get("actuation_agreement") is not None]
    safe_total: Counter = Counter()
    for r in per_adl.values():
        safe_total.update(r.get("safe_reasons", {}))
    n_frames = sum(r["n_frames"] for r in per_adl.values())
    n_trial_frames = sum(r["trial_frames"] for r in per_adl.values())
    n_adl = len(per_adl)
    notes = [
        f"User {subject}: its last trial of each of the {n_adl} ADLs is played in the MuJoCo "
        f"Shadow hand; the controller was fitted once on its other {len(train)} trials "
        f"(dim={dim}).",
        "Oracle = the profile's actuation for each frame's TRUE sub-task and the SIMULATED "
        "force state (a perfect controller); it measures the simulation and the profile, not "
        "the learning.",
        "Success = the object held > 3 cm above the table, touching only the hand, for >= 1 s. "
        "The user's arm lifts only once the hand holds the object.",
        f"{n_frames} of the trials' {n_trial_frames} frames (50 ms) are played: each trial up "
        "to the end of the segment after its first lift; the later sub-tasks are not "
        "simulated.",
        "Actuation agreement = share of the controller's frames whose actuation equals the "
        "oracle's for the same frame (true sub-task, force state of that episode). The first "
        f"{warmup} frames ({warmup / 20:g} s) are always the safe actuation (warming_up), so "
        "'actuation_agreement_after_warmup' is also given.",
        "Fail-safe decisions: frames where the controller answered the safe actuation "
        f"('{getattr(profile, 'safe_actuation', 'hold')}'), counted by reason "
        "(warming_up: window not yet full; no_subtask: no sub-task recognised yet; "
        "low_confidence: a layer below its threshold).",
        "Single episodes are chaotic (contacts): a different placement seed can flip one "
        "outcome; judge rates, not single ADLs.",
    ]
    if success_rate:
        parts = [f"{k} {v:.0%}" for k, v in success_rate.items()]
        notes.insert(1, "Grasp success: " + ", ".join(parts) + (
            f"; mean controller agreement {np.mean(agree):.2f}" if agree else "") + ".")
    if fit_error:
        notes.append(f"The controller could not be fitted: {fit_error}")
    return {
        "controller": controller_name or "none",
        "fit_error": fit_error,
        "subject": subject,
        "n_episodes": len(episodes),
        "per_adl": per_adl,
        "success_rate": success_rate,
        "safe_reasons": dict(safe_total.most_common()),
        "episodes": episodes,
        "plotted_adl": plotted,
        "notes": notes,
        "fit_s": round(fit_s, 3),
        "timings_s": {"fit": round(fit_s, 3), "simulation": round(wall_s, 3),
                      "total": round(time.perf_counter() - t_start, 3)},
        "sim_speed": {
            "sim_s": round(sim_s, 3),
            "wall_s": round(wall_s, 3),
            "realtime_factor": round(sim_s / wall_s, 2) if wall_s > 0 else None,
        },
        "protocol": {
            "frame_s": 0.05,
            "control_dt_s": env.control_dt_s,
            "success": f"object base > {LIFT_HEIGHT_M * 100:.0f} cm above the table, touching "
                       f"only the hand, for >= {HOLD_S:.1f} s",
            "lift_m": LIFT_M,
            "seed": seed,
            "max_frames": max_frames,
            "frames_played": n_frames,
            "trace_every": trace_every,
        },
        "paper": {
            "note": "The paper simulates the Shadow hand in PyBullet (Fig. 6a) and reports no "
                    "closed-loop success figures; live closed-loop experiments are its future "
                    "work.",
        },
    }


def _trace_panel(ax, ep: dict[str, Any]) -> None:
    import matplotlib.pyplot as plt

    tr = ep["trace"]
    t = np.array([r["time_s"] for r in tr])
    h = np.array([r["object_height_m"] for r in tr]) * 100
    ax.plot(t, h, color="k", label="object height (cm)")
    colors = {"no_contact": "#dddddd", "touch": "#9ecae1", "slipping": "#fc9272",
              "gripping": "#74c476"}
    top = max(10.0, float(h.max()) + 2)
    for s in FORCE_STATES:
        mask = np.array([r["force_state"] == s for r in tr])
        if mask.any():
            ax.fill_between(t, top, top + 1.5, where=mask, color=colors[s], step="mid", label=s)
    acts = [r["actuation"] for r in tr]
    cmap = plt.get_cmap("tab20")
    for k, name in enumerate(dict.fromkeys(acts)):
        mask = np.array([a == name for a in acts])
        ax.fill_between(t, top + 2, top + 3.5, where=mask, color=cmap(k % 20), step="mid",
                        label=name)
    ax.set_ylim(-1, top + 4)
    ax.set_ylabel("cm")
    ok = "lifted" if ep["success"] else "not lifted"
    ax.set_title(f"{ep['adl']} ({ep['driver']}, {ok}): height, force state, actuation",
                 fontsize=9)
    ax.legend(fontsize=6, ncol=2, loc="center left", bbox_to_anchor=(1.0, 0.5))


def plot(result: dict[str, Any], path: str | Path) -> None:
    """Success per ADL (oracle vs controller) and the traces of one trial, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    adls = list(result["per_adl"])
    panels = [ep for ep in result["episodes"] if ep.get("trace")]
    fig = plt.figure(figsize=(14, 5))
    grid = fig.add_gridspec(max(1, len(panels)), 2, width_ratios=[1, 1.7])
    ax0 = fig.add_subplot(grid[:, 0])
    x = np.arange(len(adls))
    width = 0.27
    for k, who in enumerate(("oracle", "controller")):
        vals = [result["per_adl"][a].get(f"{who}_success") for a in adls]
        if any(v is not None for v in vals):
            bars = ax0.bar(x + (k - 1) * width, [float(v or 0.0) for v in vals], width,
                           label=f"{who}: held")
            ax0.bar_label(bars, labels=["" if v else ("" if v is None else "no")
                                        for v in vals], fontsize=7)
    agree = [result["per_adl"][a].get("actuation_agreement") for a in adls]
    if any(v is not None for v in agree):
        bars = ax0.bar(x + width, [v or 0.0 for v in agree], width, color="0.6",
                       label="controller: actuation agreement")
        ax0.bar_label(bars, labels=[f"{v:.2f}" if v is not None else "" for v in agree],
                      fontsize=6)
    ax0.set_xticks(x, [a.replace("_", " ") for a in adls], rotation=30, ha="right")
    ax0.set_ylim(0, 1.25)
    ax0.set_ylabel("held (1) or not (0); agreement")
    ax0.set_title("Object lifted > 3 cm for >= 1 s")
    ax0.legend(loc="upper right", fontsize=7)
    for k, ep in enumerate(panels):
        ax = fig.add_subplot(grid[k, 1])
        _trace_panel(ax, ep)
        if k == len(panels) - 1:
            ax.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
