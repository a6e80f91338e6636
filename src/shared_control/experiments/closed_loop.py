"""Closed-loop simulation: the shared controller drives the MuJoCo Shadow hand.

``run(dataset, profile, controller=None, *, dim=2048, random_state=0, trials_per_adl=1)``
(or ``run(controller, dataset, profile)``) picks the last ``trials_per_adl`` trials of every ADL,
fits a :class:`~shared_control.control.SharedController` on the other trials when no fitted
controller is given, and plays each chosen trial twice in closed loop
(:func:`shared_control.sim.closed_loop.run_episode`): with the controller, and with an *oracle*
that replays the trial's true sub-tasks through the profile (what a perfect controller would do).
The trial's EMG and accelerometer frames feed the controller; the simulation's force state comes
back every 50 ms frame; the trial's true sub-tasks move the user's arm.

A grasp succeeds when the object stays held up (base more than 3 cm above the table, touching
only the hand) for at least 1 s.
It returns a JSON-serialisable dict; ``plot(result, path)`` writes a PNG (success per ADL and the
trace of the first episode). The paper shows the simulated grips (Fig. 6a) but reports no
closed-loop figures, so the ``paper`` key only says so.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from shared_control.data import FORCE_STATES

__all__ = ["plot", "run"]


def _split(dataset, trials_per_adl: int):
    test, train = [], []
    for adl in dict.fromkeys(t.adl for t in dataset.trials):
        trials = [t for t in dataset.trials if t.adl == adl]
        trials.sort(key=lambda t: (t.subject, t.trial))
        test.extend(trials[-trials_per_adl:])
        train.extend(trials[:-trials_per_adl])
    return train, test


def _fit_controller(train, profile, dim, random_state):
    from shared_control.control import SharedController
    from shared_control.data import Dataset

    ctrl = SharedController(profile, dim=dim, n_kernels=1000, random_state=random_state)
    return ctrl.fit(Dataset(train, profile=profile))


def run(
    dataset_or_controller,
    dataset_or_profile=None,
    profile=None,
    *,
    controller=None,
    dim: int = 2048,
    random_state: int = 0,
    trials_per_adl: int = 1,
    seed: int = 0,
    keep_traces: bool = True,
    max_frames: int | None = None,
) -> dict[str, Any]:
    """Closed-loop episodes per ADL, with the controller and with the oracle.

    Parameters
    ----------
    dataset_or_controller, dataset_or_profile, profile
        Either ``(dataset, profile)`` or ``(controller, dataset, profile)``.
    controller : object, optional
        A fitted controller (``step(emg, acc, force_state)`` -> ``.actuation``). Without one, a
        ``SharedController`` is fitted on the trials not played.
    dim : int
        Hypervector dimension of the fitted controller.
    random_state : int
        Seed of the fitted controller.
    trials_per_adl : int
        Trials played per ADL (the last ones of each ADL).
    seed : int
        Seed of the object placement of every episode.
    keep_traces : bool
        Keep the per-frame trace of every episode in the result.
    max_frames : int, optional
        Play only the first ``max_frames`` frames of each trial (quick runs).

    Returns
    -------
    dict
        ``per_adl`` (success, lifted time, actuation agreement of the controller and the oracle),
        ``episodes`` (one dict per episode, with its trace), ``success_rate``, ``sim_speed``,
        ``controller`` (what drove the hand), ``protocol`` and ``paper``.
    """
    from shared_control.sim import ShadowHandADLEnv
    from shared_control.sim._env import LIFT_HEIGHT_M
    from shared_control.sim.closed_loop import (
        HOLD_S,
        LIFT_M,
        ReplayController,
        run_episode,
    )

    if hasattr(dataset_or_controller, "step"):
        controller, dataset, profile = dataset_or_controller, dataset_or_profile, profile
    else:
        dataset = dataset_or_controller
        profile = dataset_or_profile if dataset_or_profile is not None else profile
    if profile is None:
        profile = getattr(dataset, "profile", None)
    if dataset is None or profile is None:
        raise ValueError("closed_loop.run needs a dataset and a profile")
    if trials_per_adl < 1:
        raise ValueError(f"trials_per_adl must be >= 1, got {trials_per_adl!r}")

    train, test = _split(dataset, trials_per_adl)
    controller_name = type(controller).__name__ if controller is not None else None
    fit_error = None
    fit_s = 0.0
    if controller is None:
        if train:
            t0 = time.perf_counter()
            try:
                controller = _fit_controller(train, profile, dim, random_state)
                controller_name = f"SharedController(dim={dim}) fitted on {len(train)} trials"
            except Exception as exc:  # report the failure, still run the oracle
                fit_error = f"{type(exc).__name__}: {exc}"
            fit_s = time.perf_counter() - t0
        else:
            fit_error = "no trials left to fit a controller"

    env = ShadowHandADLEnv()
    episodes = []
    sim_s = wall_s = 0.0
    try:
        for trial in test:
            runs = [("oracle", ReplayController.from_trial(trial, profile))]
            if controller is not None:
                runs.append(("controller", controller))
            for who, ctrl in runs:
                res = run_episode(env, ctrl, trial, profile=profile, seed=seed,
                                  max_frames=max_frames)
                sim_s += res.sim_time_s
                wall_s += res.wall_time_s
                ep = res.to_dict(with_trace=keep_traces)
                ep.update(driver=who, subject=str(trial.subject), trial=int(trial.trial))
                episodes.append(ep)
    finally:
        env.close()

    per_adl: dict[str, dict[str, Any]] = {}
    for ep in episodes:
        row = per_adl.setdefault(ep["adl"], {"object": ep["object"]})
        who = ep["driver"]
        for key in ("success", "max_lifted_s", "actuation_agreement"):
            row.setdefault(f"{who}_{key}", []).append(ep[key])
    for row in per_adl.values():
        for key in list(row):
            if key.endswith("_success"):
                row[key.replace("_success", "_success_rate")] = float(np.mean(row[key]))
    success_rate = {}
    for who in ("oracle", "controller"):
        vals = [ep["success"] for ep in episodes if ep["driver"] == who]
        if vals:
            success_rate[who] = float(np.mean(vals))
    return {
        "controller": controller_name or "none",
        "fit_error": fit_error,
        "fit_s": round(fit_s, 3),
        "n_episodes": len(episodes),
        "per_adl": per_adl,
        "success_rate": success_rate,
        "episodes": episodes,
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
    traced = [ep for ep in result["episodes"] if ep.get("trace")]
    # Show the first trial the oracle lifted, with every driver that played it.
    pick = next((e for e in traced if e["driver"] == "oracle" and e["success"]),
                traced[0] if traced else None)
    panels = [] if pick is None else [
        e for e in traced
        if (e["adl"], e["subject"], e["trial"]) == (pick["adl"], pick["subject"], pick["trial"])
    ]
    fig = plt.figure(figsize=(14, 5))
    grid = fig.add_gridspec(max(1, len(panels)), 2, width_ratios=[1, 1.7])
    ax0 = fig.add_subplot(grid[:, 0])
    x = np.arange(len(adls))
    for k, who in enumerate(("oracle", "controller")):
        vals = [result["per_adl"][a].get(f"{who}_success_rate") for a in adls]
        if any(v is not None for v in vals):
            bars = ax0.bar(x + (k - 0.5) * 0.38, [v or 0.0 for v in vals], 0.38, label=who)
            ax0.bar_label(bars, labels=[f"{v:.0%}" if v is not None else "" for v in vals],
                          fontsize=7)
    ax0.set_xticks(x, [a.replace("_", " ") for a in adls], rotation=30, ha="right")
    ax0.set_ylim(0, 1.12)
    ax0.set_ylabel("grasp success rate")
    ax0.set_title("Object lifted > 3 cm for >= 1 s")
    ax0.legend(loc="upper right", fontsize=8)
    for k, ep in enumerate(panels):
        ax = fig.add_subplot(grid[k, 1])
        _trace_panel(ax, ep)
        if k == len(panels) - 1:
            ax.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
