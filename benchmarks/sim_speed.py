"""Simulation speed of the Shadow-hand environment: per-step cost and a 60 s episode.

Run: ``.venv/bin/python benchmarks/sim_speed.py`` (prints the figures; no assertions).
``--outcomes [N]`` also measures grasp outcomes over N seeds (default 3): the canonical
``grasp_and_lift`` of every object, and the oracle closed loop (the profile's actuation for every
frame's true sub-task and the simulated force state) on synthetic trials of every ADL, each
trial played up to the end of the segment after its first lift.

* physics step (2 ms) of the scene with a gripped object, in microseconds;
* environment step (10 ms = 5 physics steps + force-state detection + observation);
* a scripted 60 s task (the habitual sequence of an ADL repeated), wall time and real-time
  factor, through the closed loop at 50 ms frames.
"""

from __future__ import annotations

import platform
import sys
import time

import mujoco


def main() -> None:
    from shared_control.data import default_profile
    from shared_control.sim import ShadowHandADLEnv
    from shared_control.sim.closed_loop import (
        REACH_M,
        ReplayController,
        habitual_frames,
        run_episode,
    )

    t0 = time.perf_counter()
    env = ShadowHandADLEnv()
    print(f"mujoco {mujoco.__version__}, {platform.processor() or platform.machine()}")
    print(f"scene build + first env: {time.perf_counter() - t0:.2f} s")
    t0 = time.perf_counter()
    env.reset(seed=0, options={"object": "toothbrush"})
    print(f"reset: {(time.perf_counter() - t0) * 1e3:.1f} ms")

    env.move_arm(reach_m=REACH_M, duration_s=0.3)
    env.actuate("open_hand", n_steps=40)
    env.actuate("power_grasp", n_steps=60)
    print(f"state while measuring: {env.force_state}, {env.data.ncon} contacts")
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(env.model, env.data)
    phys = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n // 5):
        env.actuate("hold")
    step = (time.perf_counter() - t0) / (n // 5)
    print(f"physics step (2 ms):      {phys * 1e6:7.1f} us")
    print(f"env step (10 ms):         {step * 1e6:7.1f} us  "
          f"({env.control_dt_s / step:.1f}x real time)")

    profile = default_profile()
    for adl in ("brush_teeth", "drink_from_cup"):
        frames = habitual_frames(profile, adl)
        while len(frames) < 1200:  # 60 s at 20 Hz
            frames = frames + habitual_frames(profile, adl)
        frames = frames[:1200]
        ctrl = ReplayController(profile, adl, frames)
        res = run_episode(env, ctrl, profile=profile, adl=adl, subtasks=frames, seed=0)
        print(f"60 s episode {adl:15s}: {res.wall_time_s:5.2f} s wall for {res.sim_time_s:.1f} s "
              f"simulated ({res.sim_time_s / res.wall_time_s:.1f}x real time), "
              f"success={res.success}")
    if "--outcomes" in sys.argv:
        k = sys.argv.index("--outcomes")
        n = int(sys.argv[k + 1]) if len(sys.argv) > k + 1 else 3
        outcomes(env, profile, n)
    env.close()


def outcomes(env, profile, n_seeds: int) -> None:
    """Grasp outcomes over ``n_seeds`` seeds: canonical grasps, then the oracle closed loop."""
    from shared_control.data import synthetic
    from shared_control.sim import OBJECTS
    from shared_control.sim.closed_loop import (
        ReplayController,
        episode_frames,
        grasp_and_lift,
        run_episode,
    )

    t0 = time.perf_counter()
    for obj in OBJECTS:
        ok = [grasp_and_lift(env, obj=obj, seed=s)["success"] for s in range(n_seeds)]
        print(f"grasp_and_lift {obj:11s}: {sum(ok)}/{n_seeds}")
    data = synthetic.generate(profile, n_subjects=1, n_trials=n_seeds, seed=0)
    total = hits = 0
    for adl in profile.adls:
        trials = sorted((t for t in data.trials if t.adl == adl), key=lambda t: int(t.trial))
        ok = []
        for s in range(n_seeds):
            trial = trials[s % len(trials)]
            res = run_episode(env, ReplayController.from_trial(trial, profile), trial,
                              profile=profile, seed=s,
                              max_frames=episode_frames(profile, adl, trial.subtask))
            ok.append(res.success)
        total += len(ok)
        hits += sum(ok)
        print(f"oracle closed loop {adl:15s}: {sum(ok)}/{len(ok)} "
              f"({''.join('+' if o else '-' for o in ok)})")
    print(f"oracle closed loop, all ADLs: {hits}/{total} = {hits / total:.0%} "
          f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
