"""Suite speed: environment steps per second for every task under a random policy.

One control step is 0.1 s of simulated time = 10 RK4 physics steps of 0.01 s (the hydrodynamic
callback runs at each of the 4 stages, so the hull model is exact at any step; 0.01 s keeps
RK4's error on the hull's slowest-to-fastest poles, ~0.1-2 rad/s, far below 1e-6). Prints, per
task, steps/s (best of ``--repeats`` runs of ``--steps`` steps, auto-resetting at the time
limit; wall clock and process CPU time, which is robust to other jobs on the machine) and the
ratio of a full step to its bare physics (``physics.step(10)``), all measured in one run.
Run: ``.venv/bin/python bench/bench_suite.py [--steps 2000] [--repeats 3]``
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from usv_mj import suite  # noqa: E402

TARGET = 2000.0  # steps/s for a single-vessel task (issue 6)


def _timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def measure(domain: str, task: str, steps: int, repeats: int, policy: str = "random") -> dict:
    """Steps/s of one task under a random (uniform in [-1, 1]) or a zero ``policy``."""
    env = suite.load(domain, task, task_kwargs={"random": 0})
    actions = np.random.RandomState(0).uniform(-1.0, 1.0, (steps, *env.action_spec().shape))
    if policy == "zero":
        actions[:] = 0.0

    def run():
        time_step = env.reset()
        for action in actions:
            if time_step.last():
                time_step = env.reset()
            time_step = env.step(action)

    def physics_only():
        for _ in range(steps):
            env.physics.step(env._n_sub_steps)  # noqa: SLF001 - the substeps of one control step

    run()  # warm up (numba, reference tables)
    env_wall, env_cpu = (min(x) for x in zip(*(_timed(run) for _ in range(repeats))))
    env.reset()
    phys_wall, phys_cpu = (min(x) for x in zip(*(_timed(physics_only) for _ in range(repeats))))
    return {"task": f"{domain}.{task}", "vessels": len(env.physics.vessels), "wall": steps / env_wall,
            "cpu": steps / env_cpu, "ratio": env_cpu / phys_cpu}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tasks", nargs="*", default=None, help="domain.task names (default: all)")
    args = parser.parse_args(argv)
    tasks = [tuple(t.split(".")) for t in args.tasks] if args.tasks else suite.ALL_TASKS
    print(f"{'task':28s} {'vessels':>7s} {'steps/s wall':>13s} {'steps/s cpu':>12s} {'step/physics':>13s}")
    for domain, task in tasks:
        r = measure(domain, task, args.steps, args.repeats)
        flag = "" if r["vessels"] > 1 or r["cpu"] >= TARGET else f"  < target {TARGET:.0f}"
        print(f"{r['task']:28s} {r['vessels']:7d} {r['wall']:13.0f} {r['cpu']:12.0f} {r['ratio']:12.2f}x{flag}")


if __name__ == "__main__":
    main()
