"""Closed-loop experiment: whole trials played in the MuJoCo Shadow hand, oracle beside controller.

Signature (used by the report)::

    result = run(dataset, profile, dim=10_000, n_kernels=1000, random_state=0)
    plot(result, "closed_loop.png")

1. **Split.** For each user (``subjects``: the first N subjects, sorted, or a list of names),
   the last trial of every ADL is held out and played; a
   :class:`~shared_control.control.SharedController` is fitted once on that user's other trials
   (all ADLs together), as the paper fits per user. If the user has a single trial of an ADL,
   the other subjects' trials of that ADL are added.
2. **Play.** Each held-out trial is played whole, once per placement seed (``seeds``), by the
   **oracle** (:class:`~shared_control.sim.OracleController`: the profile's actuation for each
   frame's true sub-task and the simulated force state) and by the **controller** (fed the
   trial's recorded EMG and accelerometer frames and the simulated force state), through
   :func:`shared_control.sim.run_episode` on ``gymnasium.make(ENV_ID)``.
3. **Aggregate.** Success rates and drops of both drivers, per ADL and overall, the controller's
   actuation agreement and fail-safe reasons, and a compact decision trace.

Success (see :mod:`shared_control.sim.episode`): the object is lifted in the profile's first
carry stretch and never dropped while the profile has it carried; releases the profile makes are
not drops. The paper shows the simulated grips (Fig. 6a) but reports no closed-loop figures.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path
from typing import Any

import gymnasium
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from shared_control._numbers import check_number
from shared_control.control import SharedController
from shared_control.data import FORCE_STATES, Dataset
from shared_control.experiments import metrics
from shared_control.sim import (
    ACTUATIONS,
    ENV_ID,
    FrameRecorder,
    OracleController,
    render_filmstrip,
    run_episode,
)

__all__ = ["plot", "run"]


def _split(dataset, subject: str):
    """(train, test): the subject's last trial per ADL is the test set."""
    trials = list(dataset.trials)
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
    return train, test


def _subjects(dataset, subjects) -> list[str]:
    names = sorted(dict.fromkeys(str(t.subject) for t in dataset.trials))
    if not names:
        raise ValueError("closed_loop.run: the dataset has no trials")
    if subjects is None:
        return names
    if isinstance(subjects, int) and not isinstance(subjects, bool):  # a count, not names
        return names[:check_number(subjects, "subjects", low=1, integer=True)]
    chosen = [str(s) for s in ([subjects] if isinstance(subjects, str) else subjects)]
    missing = [s for s in chosen if s not in names]
    if missing or not chosen:
        raise ValueError(f"closed_loop.run: subjects {missing or chosen} not in the dataset "
                         f"(subjects: {', '.join(names)})")
    return chosen


def _seeds(seeds) -> list[int]:
    if isinstance(seeds, int) and not isinstance(seeds, bool):  # a count, not the seeds
        return list(range(check_number(seeds, "seeds", low=1, integer=True)))
    out = [int(s) for s in seeds]
    if not out:
        raise ValueError("seeds must not be empty")
    return out


def _compact_trace(trace: list[dict], every: int) -> list[dict]:
    """Every ``every``-th frame, plus every frame where the driven actuation changes."""
    rows, prev = [], None
    for row in trace:
        change = row["actuation"] != prev
        prev = row["actuation"]
        if row["frame"] % every and not change:
            continue
        rows.append({k: row[k] for k in ("frame", "time_s", "subtask", "pred_subtask",
                                         "force_state", "truth", "actuation", "safe",
                                         "fault", "lifted")}
                    | {"object_height_cm": round(100 * row["object_height_m"], 1)})
    return rows


def _letgo(trace: list[dict], trial, profile) -> tuple[list[float], int]:
    """Let-go latencies (ms) of one episode and how many were missed (``metrics``: the hand
    must open on an object it holds; a missed one still held it when the sub-task ended)."""
    if not trace or trial.adl not in profile.adls:
        return [], 0
    stream = metrics.DecisionStream(
        actuation=tuple(r["actuation"] for r in trace), safe=tuple(bool(r["safe"]) for r in trace),
        reason=tuple(r["safe"] for r in trace), adl=tuple(r["pred_adl"] for r in trace),
        subtask=tuple(r["pred_subtask"] for r in trace), recalled=(None,) * len(trace))
    truth = metrics.TrialTruth(
        adl=trial.adl, subtask=tuple(r["subtask"] for r in trace),
        force_state=tuple(r["force_state"] for r in trace),
        segment=tuple(int(g) for g in trial.segment[:len(trace)]),
        frame_rate_hz=float(trial.frame_rate_hz))
    m = metrics.evaluate(stream, truth, profile)
    return m.latencies_ms[m.letgo].tolist(), int(m.missed[m.letgo].sum())


def _letgo_summary(episodes: list[dict]) -> dict[str, Any]:
    lat = [v for e in episodes for v in e["letgo_ms"]]
    return {"n": len(lat), "missed": int(sum(e["letgo_missed"] for e in episodes)),
            "p50_ms": float(np.percentile(lat, 50)) if lat else None,
            "p90_ms": float(np.percentile(lat, 90)) if lat else None}


def _rate(values) -> float | None:
    values = list(values)
    return round(float(np.mean(values)), 4) if values else None


def run(
    dataset,
    profile=None,
    *,
    controller=None,
    dim: int = 2048,
    n_kernels: int = 1000,
    random_state: int = 0,
    subjects: int | list[str] | None = 1,
    seeds: int | list[int] = 1,
    adls: list[str] | None = None,
    max_frames: int | None = None,
    trace_every: int = 10,
    keep_traces: bool = True,
    filmstrip: str | Path | None = None,
) -> dict[str, Any]:
    """Closed-loop episodes of whole trials, with the oracle and with the fitted controller.

    Parameters
    ----------
    dataset : Dataset
        Trials of one or more subjects (each with at least one trial per ADL played).
    profile : Profile, optional
        Default ``dataset.profile``.
    controller : object, optional
        A fitted controller (``step(emg, acc, force_state)`` -> ``.actuation``) used for every
        user instead of fitting one per user.
    dim : int
        Hypervector dimension of the fitted controllers (bits).
    n_kernels : int
        ROCKET kernels of their sub-task classifier.
    random_state : int
        Seed of the fitted controllers.
    subjects : int, list of str or None
        The users: the first ``subjects`` subjects (sorted), these names, or all (None).
    seeds : int or list of int
        Object placement seeds: ``range(seeds)`` or these; every trial is played per seed.
    adls : list of str, optional
        Play only these ADLs (the controller is still fitted on all).
    max_frames : int, optional
        Play at most this many frames of each trial (default: whole trials).
    trace_every : int
        Subsampling of the compact decision trace kept per ADL (frames).
    keep_traces : bool
        Keep the full per-frame traces of one ADL's first pair of episodes (for :func:`plot`).
    filmstrip : str or Path, optional
        Write six frames of the first controller episode, each with its side strip, to this
        PNG (:func:`shared_control.sim.render_filmstrip`; needs an OpenGL context, and the
        result's ``filmstrip_error`` says why when there is none).

    Returns
    -------
    dict
        JSON-ready: ``success_rate``, ``drops`` and ``letgo`` (let-go latency p50 / p90 ms,
        count, missed) per driver, ``controller_vs_oracle``,
        ``per_adl`` (rates, drops, agreement, fail-safe reasons, a compact trace), ``episodes``
        (summaries), ``safe_reasons``, ``fault_kinds``, ``notes``, ``timings_s``,
        ``sim_speed``, ``protocol``, ``controller``, ``fit_error`` and ``paper``.
    """
    t_start = time.perf_counter()
    if profile is None:
        profile = getattr(dataset, "profile", None)
    if dataset is None or profile is None:
        raise ValueError("closed_loop.run needs a dataset and a profile")
    if max_frames is not None:
        max_frames = check_number(max_frames, "max_frames", low=1, integer=True)
    trace_every = check_number(trace_every, "trace_every", low=1, integer=True)
    users = _subjects(dataset, subjects)
    seed_list = _seeds(seeds)

    env = gymnasium.make(ENV_ID)
    episodes: list[dict[str, Any]] = []
    kept: dict[str, dict] = {}  # the full traces of one ADL's first episodes, per driver
    plotted: str | None = None
    fit_errors: dict[str, str] = {}
    fit_s = sim_s = wall_s = 0.0
    safe_total: Counter = Counter()
    faults_total: Counter = Counter()
    compact: dict[str, list] = {}
    n_train = 0
    strip: dict[str, Any] = {"path": None, "error": None}
    try:
        for user in users:
            train, test = _split(dataset, user)
            if adls is not None:
                test = [t for t in test if t.adl in adls]
            ctrl = controller
            if ctrl is None:
                t0 = time.perf_counter()
                try:
                    if not train:
                        raise ValueError("no trials left to fit a controller")
                    ctrl = SharedController(profile, dim=dim, n_kernels=n_kernels,
                                            random_state=random_state)
                    ctrl.fit(Dataset(train, profile=profile))
                    n_train += len(train)
                except Exception as exc:  # report the failure, still run the oracle
                    fit_errors[user] = f"{type(exc).__name__}: {exc}"
                    ctrl = None
                fit_s += time.perf_counter() - t0
            for trial in test:
                for seed in seed_list:
                    drivers = [("oracle", OracleController(profile, trial))]
                    if ctrl is not None:
                        drivers.append(("controller", ctrl))
                    for who, driver in drivers:
                        film = None
                        if filmstrip and who == "controller" and strip["path"] is None \
                                and strip["error"] is None:
                            n = len(trial.subtask) if max_frames is None else max_frames
                            film = FrameRecorder(every=max(1, -(-n // 6)))
                        try:
                            res = run_episode(env, driver, trial, profile=profile, seed=seed,
                                              max_frames=max_frames, on_frame=film)
                        except RuntimeError as exc:  # no OpenGL context for the filmstrip
                            if film is None:
                                raise
                            strip["error"] = str(exc)
                            res = run_episode(env, driver, trial, profile=profile, seed=seed,
                                              max_frames=max_frames)
                        if film is not None and strip["error"] is None:
                            strip["path"] = str(render_filmstrip(filmstrip, film, n=6))
                        sim_s += res.sim_time_s
                        wall_s += res.wall_time_s
                        ep = res.to_dict(with_trace=False)
                        go, go_missed = _letgo(res.trace, trial, profile)
                        ep.update(driver=who, subject=user, n_safe=res.n_safe, letgo_ms=go,
                                  letgo_missed=go_missed)
                        episodes.append(ep)
                        if who == "controller":
                            safe_total.update(res.safe_reasons)
                            faults_total.update(res.fault_kinds)
                            compact.setdefault(trial.adl, _compact_trace(res.trace,
                                                                         trace_every))
                        if keep_traces and plotted in (None, trial.adl) and who not in kept:
                            plotted = trial.adl
                            kept[who] = ep | {"trace": res.trace}
    finally:
        env.close()

    per_adl: dict[str, dict[str, Any]] = {}
    for adl in dict.fromkeys(e["adl"] for e in episodes):
        eps = [e for e in episodes if e["adl"] == adl]
        row: dict[str, Any] = {"object": eps[0]["object"],
                               "n_episodes": sum(e["driver"] == "oracle" for e in eps)}
        for who in ("oracle", "controller"):
            mine = [e for e in eps if e["driver"] == who]
            if not mine:
                continue
            row[f"{who}_success"] = _rate(e["success"] for e in mine)
            row[f"{who}_drops"] = int(sum(e["drops"] for e in mine))
            row[f"{who}_agreement"] = _rate(e["actuation_agreement"] for e in mine
                                            if e["actuation_agreement"] is not None)
            row[f"{who}_letgo"] = _letgo_summary(mine)
        mine = [e for e in eps if e["driver"] == "controller"]
        if mine:
            reasons: Counter = Counter()
            for e in mine:
                reasons.update(e["safe_reasons"])
            frames = sum(e["n_frames"] for e in mine)
            row.update(safe_share=round(sum(e["n_safe"] for e in mine) / max(1, frames), 4),
                       safe_reasons=dict(reasons.most_common()),
                       decision_trace=compact.get(adl, []))
        per_adl[adl] = row

    success_rate, drops, letgo = {}, {}, {}
    for who in ("oracle", "controller"):
        mine = [e for e in episodes if e["driver"] == who]
        if mine:
            success_rate[who] = _rate(e["success"] for e in mine)
            drops[who] = int(sum(e["drops"] for e in mine))
            letgo[who] = _letgo_summary(mine)
    ratio = None
    if success_rate.get("oracle") and "controller" in success_rate:
        ratio = round(success_rate["controller"] / success_rate["oracle"], 4)
    n_frames = sum(e["n_frames"] for e in episodes if e["driver"] == "oracle")
    n_pairs = sum(e["driver"] == "oracle" for e in episodes)
    notes = [
        f"Users {', '.join(users)}: each user's last trial of each ADL is played whole in the "
        f"MuJoCo Shadow hand ({n_pairs} trials x placement seeds, {n_frames} frames of 50 ms "
        "per driver); the controller was fitted per user on the other trials "
        f"(dim={dim}, n_kernels={n_kernels}).",
        "Oracle = the profile's actuation for each frame's TRUE sub-task and the SIMULATED force "
        "state (a perfect controller): it measures the simulation and the profile, not the "
        "learning.",
        "Success = the object is lifted in the profile's first carry stretch and never dropped "
        "while the profile has it carried (from a lifting sub-task to the sub-task whose "
        "actuation opens the hand; the put-down may rest it on the table). A drop = not held "
        "up for 0.25 s. Releases the profile makes are not drops.",
        "Actuation agreement = share of frames whose actuation equals the profile's for the "
        "true sub-task and that episode's force state.",
        "Let-go latency = from the first frame of a sub-task in which the profile opens the "
        "hand on the object it still holds to the first frame the hand is sent that opening "
        "(missed: still held when the sub-task ends); the prosthesis keeps gripping until "
        "the controller opens it.",
        "Fail-safe decisions are counted by reason (a frame may carry several).",
        "Contacts are chaotic: a different placement seed can flip one outcome; judge rates "
        "over several users and seeds, not single ADLs.",
    ]
    if success_rate:
        parts = [f"{k} {v:.0%} ({drops[k]} drops)" for k, v in success_rate.items()]
        notes.insert(1, "Closed-loop success: " + ", ".join(parts) + (
            f"; controller / oracle = {ratio:.2f}" if ratio is not None else "") + ".")
    for user, err in fit_errors.items():
        notes.append(f"The controller of {user} could not be fitted: {err}")
    return {
        "controller": (type(controller).__name__ if controller is not None else
                       f"SharedController(dim={dim}, n_kernels={n_kernels}) per user"),
        "fit_error": "; ".join(f"{u}: {e}" for u, e in fit_errors.items()) or None,
        "subjects": users,
        "seeds": seed_list,
        "n_episodes": len(episodes),
        "success_rate": success_rate,
        "drops": drops,
        "letgo": letgo,
        "controller_vs_oracle": ratio,
        "per_adl": per_adl,
        "safe_reasons": dict(safe_total.most_common()),
        "fault_kinds": dict(faults_total.most_common()),
        "episodes": episodes,
        "traces": list(kept.values()),
        "filmstrip": strip["path"],
        "filmstrip_error": strip["error"],
        "plotted_adl": plotted,
        "notes": notes,
        "fit_s": round(fit_s, 3),
        "timings_s": {"fit": round(fit_s, 3), "simulation": round(wall_s, 3),
                      "total": round(time.perf_counter() - t_start, 3)},
        "sim_speed": {"sim_s": round(sim_s, 3), "wall_s": round(wall_s, 3),
                      "realtime_factor": round(sim_s / wall_s, 2) if wall_s > 0 else None},
        "protocol": {"frame_s": 0.05, "subjects": users, "seeds": seed_list,
                     "max_frames": max_frames, "frames_played": n_frames,
                     "n_training_trials": n_train, "trace_every": trace_every,
                     "dim": dim, "n_kernels": n_kernels},
        "paper": {"note": "The paper simulates the Shadow hand in PyBullet (Fig. 6a) and reports "
                          "no closed-loop success figures; live closed-loop experiments are its "
                          "future work."},
    }


def _actuation_colors() -> dict[str, Any]:
    """One colour per actuation, the same in every panel."""
    cmap = plt.get_cmap("tab20")
    return {name: cmap(k % 20) for k, name in enumerate(ACTUATIONS)}


_FORCE_COLORS = {"no_contact": "#dddddd", "touch": "#9ecae1", "slipping": "#fc9272",
                 "gripping": "#74c476"}


def _trace_panel(ax, ep: dict[str, Any], colors: dict[str, Any]) -> set[str]:
    tr = ep["trace"]
    t = np.array([r["time_s"] for r in tr])
    h = np.array([r["object_height_m"] for r in tr]) * 100
    ax.plot(t, h, color="k", lw=0.8)
    top = max(10.0, float(h.max()) + 2)
    rows = [("carried", [("carried", [r["carried"] for r in tr], "#bbbbbb")]),
            ("force", [(s, [r["force_state"] == s for r in tr], _FORCE_COLORS[s])
                       for s in FORCE_STATES]),
            ("truth", [(a, [r["truth"] == a for r in tr], colors.get(a, "k"))
                       for a in dict.fromkeys(r["truth"] for r in tr) if a]),
            ("hand", [(a, [r["actuation"] == a for r in tr], colors.get(a, "k"))
                      for a in dict.fromkeys(r["actuation"] for r in tr)])]
    used = set()
    for k, (label, layers) in enumerate(rows):
        y0 = top + 1 + 2.2 * k
        for name, mask, color in layers:
            m = np.array(mask, dtype=bool)
            if m.any():
                ax.fill_between(t, y0, y0 + 1.8, where=m, color=color, step="mid", lw=0)
                if label in ("truth", "hand"):
                    used.add(name)
        ax.text(t[0] - 0.01 * (t[-1] - t[0] + 1e-9), y0 + 0.9, label, ha="right",
                va="center", fontsize=7)
    for f in ep.get("drop_frames", []):
        ax.axvline(t[min(f, len(t) - 1)], color="red", lw=1)
    ax.set_ylim(-1, top + 1 + 2.2 * len(rows))
    ax.set_ylabel("object height (cm)", fontsize=8)
    ok = "success" if ep["success"] else f"failed, {ep['drops']} drop(s)"
    ax.set_title(f"{ep['adl']} ({ep['driver']}, {ep.get('subject')}, seed {ep['seed']}): {ok}",
                 fontsize=9)
    return used


def plot(result: dict[str, Any], path: str | Path) -> None:
    """Success per ADL (oracle vs controller) and the traces of one trial, as a PNG."""
    matplotlib.use("Agg")

    adls = list(result["per_adl"])
    panels = [ep for ep in result.get("traces", []) if ep.get("trace")]
    colors = _actuation_colors()
    fig = plt.figure(figsize=(13, 3.2 + 2.4 * max(1, len(panels))))
    grid = fig.add_gridspec(max(1, len(panels)), 2, width_ratios=[1, 2.2])
    ax0 = fig.add_subplot(grid[:, 0])
    x = np.arange(len(adls))
    width = 0.38
    for k, who in enumerate(("oracle", "controller")):
        vals = [result["per_adl"][a].get(f"{who}_success") for a in adls]
        if all(v is None for v in vals):
            continue
        rate = (result.get("success_rate") or {}).get(who)
        drop = (result.get("drops") or {}).get(who)
        label = who if rate is None else f"{who}: {rate:.0%} success, {drop} drops"
        bars = ax0.bar(x + (k - 0.5) * width, [100 * (v or 0.0) for v in vals], width,
                       label=label, color=("0.45", "#3182bd")[k])
        drops = [result["per_adl"][a].get(f"{who}_drops", 0) for a in adls]
        # a failed episode without a drop has no bar: say 0% so it does not look missing
        ax0.bar_label(bars, labels=[f"{d} drop" if d else "0%" if not v else ""
                                    for d, v in zip(drops, vals, strict=True)], fontsize=7)
    ax0.set_xticks(x, [a.replace("_", " ") for a in adls], rotation=30, ha="right", fontsize=8)
    ax0.set_ylim(0, 130)
    ax0.set_yticks(range(0, 101, 20))
    ax0.set_ylabel("success (%)")
    ratio = result.get("controller_vs_oracle")
    users = ", ".join(str(u) for u in result.get("subjects") or [])
    ax0.set_title("Whole trials held without a drop" + (f" ({users})" if users else "")
                  + ("" if ratio is None else f"\ncontroller / oracle = {ratio:.0%}"),
                  fontsize=9)
    ax0.legend(loc="upper center", fontsize=8, ncol=1)
    used: set[str] = set()
    for k, ep in enumerate(panels):
        ax = fig.add_subplot(grid[k, 1])
        used |= _trace_panel(ax, ep, colors)
        if k == len(panels) - 1:
            ax.set_xlabel("time (s)")
    handles = [Patch(color=_FORCE_COLORS[s], label=s.replace("_", " ")) for s in FORCE_STATES]
    handles += [Patch(color=colors[a], label=a) for a in colors if a in used]
    fig.legend(handles=handles, loc="lower center", ncol=min(8, len(handles)), fontsize=7,
               frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
