"""Simulation speed of the Shadow-hand environment: per-step cost and a 60 s episode.

Run: ``.venv/bin/python benchmarks/sim_speed.py`` (prints the figures; no assertions).

* physics step (2 ms) of the scene with a gripped object, in microseconds;
* environment step (10 ms = 5 physics steps + force-state detection + observation);
* a scripted 60 s task (the habitual sequence of an ADL repeated), wall time and real-time
  factor, through the closed loop at 50 ms frames.
"""

from __future__ import annotations

import platform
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
    env.close()


if __name__ == "__main__":
    main()
