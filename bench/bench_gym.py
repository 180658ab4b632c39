"""The Gymnasium adapter's step against the dm_control step it wraps, for every suite task.

    python bench/bench_gym.py [--steps 1000] [--repeats 5] [--tasks track.td1 ...]

Per task, a zero action, interleaved, best of ``--repeats`` runs of ``--steps`` steps (resetting
at each episode's end), process CPU time: ``SuiteEnv.step`` (``gym``), the same with the numpy
flatten it had before ``kernels.flatten_f32`` (``gym, numpy flatten``: the observation dict
concatenated as float64, clipped, cast), the wrapped dm_control ``Environment.step`` (``dm``) and
``physics.step`` of its substeps (``physics``). Prints steps/s and gym / dm, gym / physics.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from usv_mj import suite  # noqa: E402
from usv_mj.suite.gym import SuiteEnv, _flatten_numpy  # noqa: E402


def measure(domain: str, task: str, steps: int, repeats: int) -> dict:
    env = SuiteEnv(domain, task)
    dm, compiled = env.dm_env, env._flatten
    zero, zero64 = np.zeros(env.action_space.shape, np.float32), np.zeros(env.action_space.shape)

    def gym():
        env.reset(seed=0)
        for _ in range(steps):
            if env.step(zero)[3]:
                env.reset()

    def gym_numpy():
        env._flatten = lambda observation: _flatten_numpy(tuple(observation.values()))
        try:
            gym()
        finally:
            env._flatten = compiled

    def dm_step():
        time_step = dm.reset()
        for _ in range(steps):
            if time_step.last():
                time_step = dm.reset()
            time_step = dm.step(zero64)

    def physics():
        dm.reset()
        for _ in range(steps):
            dm.physics.step(dm._n_sub_steps)  # noqa: SLF001

    gym()  # warm-up: numba's cache, the reference tables
    runs = {"gym": gym, "gym, numpy flatten": gym_numpy, "dm": dm_step, "physics": physics}
    best = dict.fromkeys(runs, np.inf)
    for _ in range(repeats):
        for name, fn in runs.items():
            start = time.process_time()
            fn()
            best[name] = min(best[name], time.process_time() - start)
    env.close()
    return {"task": f"{domain}.{task}", **{name: steps / t for name, t in best.items()},
            "gym/dm": best["gym"] / best["dm"], "gym/physics": best["gym"] / best["physics"],
            "numpy/dm": best["gym, numpy flatten"] / best["dm"]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--tasks", nargs="*", default=None, help="domain.task names (default: all)")
    args = parser.parse_args(argv)
    tasks = [tuple(t.split(".")) for t in args.tasks] if args.tasks else suite.ALL_TASKS
    print(f"load average {os.getloadavg()[0]:.2f} at the start; steps/s of process CPU time, best of {args.repeats}")
    print(f"{'task':24s} {'gym':>8s} {'gym, numpy flatten':>19s} {'dm':>8s} {'physics':>8s} {'gym/dm':>7s} "
          f"{'(numpy)':>8s} {'gym/physics':>11s}")
    for domain, task in tasks:
        r = measure(domain, task, args.steps, args.repeats)
        print(f"{r['task']:24s} {r['gym']:8.0f} {r['gym, numpy flatten']:19.0f} {r['dm']:8.0f} {r['physics']:8.0f} "
              f"{r['gym/dm']:7.2f} {r['numpy/dm']:8.2f} {r['gym/physics']:11.2f}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
