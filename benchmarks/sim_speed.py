"""Simulation speed and closed-loop outcomes of the Shadow-hand environment.

Run: ``.venv/bin/python benchmarks/sim_speed.py`` (prints the figures; no assertions).

* physics step (2 ms) of the scene with a gripped object, in microseconds;
* environment step (10 ms = 5 physics steps + force-state detection + observation);
* a scripted 60 s task (the habitual order of an ADL repeated) through the closed loop at
  50 ms frames, wall time and real-time factor.

``--outcomes N`` also measures grasp outcomes over N placement seeds: the canonical
``grasp_and_lift`` of every object, and the oracle closed loop on whole synthetic trials of
every ADL (1 subject, N trials, trial k with placement seed k).

``--closed-loop`` runs the closed-loop experiment (:func:`shared_control.experiments.closed_loop
.run`): whole held-out trials, the oracle beside a ``SharedController`` fitted per user, over
``--subjects S`` users x 6 ADLs x ``--seeds K`` placement seeds (``--dim``, ``--n-kernels``),
and prints the success rates and drops; its last line is
``closed_loop_success=0.XX oracle_success=0.XX drops_controller=N drops_oracle=N``.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium
import mujoco


def speed(env, profile) -> None:
    """Per-step cost and a 60 s scripted episode per ADL."""
    from shared_control.sim import EpisodePlan, OracleController, run_episode
    from shared_control.sim._script import REACH_M
    from shared_control.sim.episode import habitual_plan

    base = env.unwrapped
    t0 = time.perf_counter()
    env.reset(seed=0, options={"object": "toothbrush"})
    print(f"reset: {(time.perf_counter() - t0) * 1e3:.1f} ms")
    base.move_arm(reach_m=REACH_M, duration_s=0.3)
    base.actuate("open_hand", n_steps=40)
    base.actuate("power_grasp", n_steps=60)
    print(f"state while measuring: {base.force_state}, {base.data.ncon} contacts")
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(base.model, base.data)
    phys = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n // 5):
        env.step("hold")
    step = (time.perf_counter() - t0) / (n // 5)
    print(f"physics step (2 ms):      {phys * 1e6:7.1f} us")
    print(f"env step (10 ms):         {step * 1e6:7.1f} us  "
          f"({base.control_dt_s / step:.1f}x real time)")
    for adl in ("brush_teeth", "drink_from_cup"):
        labels: list[str] = []
        while len(labels) < 1200:  # 60 s at 20 Hz
            labels += list(habitual_plan(profile, adl).subtasks)
        plan = EpisodePlan(adl, tuple(labels[:1200]))
        res = run_episode(env, OracleController(profile, plan), plan, profile=profile, seed=0)
        print(f"60 s episode {adl:15s}: {res.wall_time_s:5.2f} s wall for {res.sim_time_s:.1f} s "
              f"simulated ({res.sim_time_s / res.wall_time_s:.1f}x real time), "
              f"success={res.success}, drops={res.drops}")


def outcomes(env, profile, n_seeds: int) -> None:
    """Grasp outcomes over ``n_seeds`` seeds: canonical grasps, then the oracle on whole trials."""
    from shared_control.data import synthetic
    from shared_control.sim import OBJECTS, OracleController, run_episode
    from shared_control.sim._script import grasp_and_lift

    t0 = time.perf_counter()
    for obj in OBJECTS:
        ok = [grasp_and_lift(env.unwrapped, obj=obj, seed=s)["success"] for s in range(n_seeds)]
        print(f"grasp_and_lift {obj:11s}: {sum(ok)}/{n_seeds}")
    data = synthetic.generate(profile, n_subjects=1, n_trials=n_seeds, seed=0)
    total = hits = drops = 0
    for adl in profile.adls:
        trials = sorted((t for t in data.trials if t.adl == adl), key=lambda t: int(t.trial))
        marks = []
        for s, trial in enumerate(trials):
            res = run_episode(env, OracleController(profile, trial), trial, profile=profile,
                              seed=s)
            marks.append("+" if res.success else "-")
            hits += res.success
            drops += res.drops
            total += 1
        print(f"oracle closed loop {adl:15s}: {marks.count('+')}/{len(marks)} ({''.join(marks)})")
    print(f"oracle closed loop, whole trials: {hits}/{total} = {hits / total:.0%}, {drops} drops "
          f"({time.perf_counter() - t0:.0f} s)")


def closed_loop(args, profile) -> None:
    """The closed-loop experiment over users x ADLs x seeds."""
    from shared_control.data import synthetic
    from shared_control.experiments import closed_loop as experiment

    data = synthetic.generate(profile, n_subjects=max(4, args.subjects), n_trials=5,
                              seed=args.data_seed)
    r = experiment.run(data, profile, dim=args.dim, n_kernels=args.n_kernels,
                       random_state=0, subjects=args.subjects, seeds=args.seeds,
                       keep_traces=False)
    for adl, row in r["per_adl"].items():
        print(f"{adl:16s} oracle {row['oracle_success']:.2f} ({row['oracle_drops']} drops)  "
              f"controller {row.get('controller_success', float('nan')):.2f} "
              f"({row.get('controller_drops', 0)} drops)  agreement "
              f"{row.get('controller_agreement') or float('nan'):.2f}")
    print(f"episodes: {r['n_episodes']}, timings: {r['timings_s']}, "
          f"real-time factor {r['sim_speed']['realtime_factor']}")
    print(f"safe reasons: {r['safe_reasons']}; faults: {r['fault_kinds']}")
    if args.json:
        import json

        with open(args.json, "w") as f:
            json.dump(r, f, indent=1)
    sr, dr = r["success_rate"], r["drops"]
    print(f"closed_loop_success={sr.get('controller', float('nan')):.2f} "
          f"oracle_success={sr['oracle']:.2f} drops_controller={dr.get('controller', 0)} "
          f"drops_oracle={dr['oracle']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--outcomes", type=int, nargs="?", const=3, default=None,
                        metavar="N", help="grasp outcomes over N seeds (default 3)")
    parser.add_argument("--closed-loop", action="store_true",
                        help="the closed-loop experiment (oracle and fitted controller)")
    parser.add_argument("--subjects", type=int, default=1, help="users (default 1)")
    parser.add_argument("--seeds", type=int, default=1, help="placement seeds (default 1)")
    parser.add_argument("--dim", type=int, default=10_000, help="hypervector bits (10000)")
    parser.add_argument("--n-kernels", type=int, default=1000, help="ROCKET kernels (1000)")
    parser.add_argument("--data-seed", type=int, default=0, help="synthetic twin seed (0)")
    parser.add_argument("--no-speed", action="store_true", help="skip the speed figures")
    parser.add_argument("--json", default=None, help="write the closed-loop result here")
    args = parser.parse_args()

    from shared_control.data import default_profile
    from shared_control.sim import ENV_ID

    t0 = time.perf_counter()
    env = gymnasium.make(ENV_ID)
    print(f"mujoco {mujoco.__version__}, {platform.processor() or platform.machine()}")
    print(f"scene build + first env: {time.perf_counter() - t0:.2f} s")
    profile = default_profile()
    if not args.no_speed:
        speed(env, profile)
    if args.outcomes:
        outcomes(env, profile, args.outcomes)
    env.close()
    if args.closed_loop:
        closed_loop(args, profile)


if __name__ == "__main__":
    main()
