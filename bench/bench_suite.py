"""Suite speed: environment steps per second for every task under a random policy.

One control step is 0.1 s of simulated time = 10 RK4 physics steps of 0.01 s (the hydrodynamic
callback runs at each of the 4 stages, so the hull model is exact at any step; 0.01 s keeps
RK4's error on the hull's slowest-to-fastest poles, ~0.1-2 rad/s, far below 1e-6). Prints, per
task, steps/s (best of ``--repeats`` runs of ``--steps`` steps, auto-resetting at the time
limit; wall clock and process CPU time, which is robust to other jobs on the machine) and the
ratio of a full step to its bare physics (``physics.step(10)``: dm_control's step, i.e. ``mj_step``
of 10 substeps, ``mj_step1`` and its invalid-state check), all measured in one run; ``raw`` is the
same ratio against ``mujoco.mj_step(model, data, 10)`` alone. The first row, ``floor``, is
dm_control's own ``control.Environment`` around a trivial task on the one-hull model (the action
copied into ``ctrl``, the observation a copy of ``qpos``, reward 0): what any task pays.
Run: ``.venv/bin/python bench/bench_suite.py [--steps 2000] [--repeats 3] [--policy zero]``
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import collections  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from usv_mj import suite  # noqa: E402  (before dm_control: it picks the GL backend)
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_env import specs  # noqa: E402

from usv_mj.suite import usv  # noqa: E402

TARGET = 2000.0  # steps/s for a single-vessel task (issue 6)


def _timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


class Trivial(base.Task):
    """The floor's task: the action into ``ctrl``, a copy of ``qpos`` observed, reward 0."""

    def action_spec(self, physics):
        return specs.BoundedArray((3,), np.float64, -1.0, 1.0, name="thrust")

    def initialize_episode(self, physics):
        pass

    def before_step(self, action, physics):
        physics.data.ctrl[:3] = action

    def get_observation(self, physics):
        return collections.OrderedDict(qpos=physics.data.qpos.copy())

    def get_reward(self, physics):
        return 0.0


def floor_env():
    """dm_control's Environment around :class:`Trivial` on the suite's one-hull Physics."""
    return control.Environment(usv.Physics.for_fleet(1), Trivial(random=0), time_limit=40.0, control_timestep=0.1)


def measure(domain: str, task: str, steps: int, repeats: int, policy: str = "random") -> dict:
    """Steps/s of one task under a random (uniform in [-1, 1]) or a zero ``policy`` (domain
    "floor": the trivial task of :func:`floor_env`)."""
    env = floor_env() if domain == "floor" else suite.load(domain, task, task_kwargs={"random": 0})
    actions = np.random.RandomState(0).uniform(-1.0, 1.0, (steps, *env.action_spec().shape))
    if policy == "zero":
        actions[:] = 0.0
    model, data = env.physics.model.ptr, env.physics.data.ptr

    def run():
        time_step = env.reset()
        for action in actions:
            if time_step.last():
                time_step = env.reset()
            time_step = env.step(action)

    def physics_only():
        for _ in range(steps):
            env.physics.step(env._n_sub_steps)  # noqa: SLF001 - the substeps of one control step

    def raw():
        for _ in range(steps):
            mujoco.mj_step(model, data, env._n_sub_steps)  # noqa: SLF001

    run()  # warm up (numba, reference tables)
    times = {run: [], physics_only: [], raw: []}
    for _ in range(repeats):  # interleaved: a load change on the machine hits all three alike
        for fn, out in times.items():
            if fn is not run:
                env.reset()
            out.append(_timed(fn))
    (env_wall, env_cpu), (_, phys_cpu), (_, raw_cpu) = ((min(w for w, _ in t), min(c for _, c in t))
                                                        for t in times.values())
    return {"task": "floor (trivial task)" if domain == "floor" else f"{domain}.{task}",
            "vessels": len(env.physics.vessels), "wall": steps / env_wall, "cpu": steps / env_cpu,
            "ratio": env_cpu / phys_cpu, "raw": env_cpu / raw_cpu}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tasks", nargs="*", default=None, help="domain.task names (default: all)")
    parser.add_argument("--policy", choices=("random", "zero"), default="random")
    args = parser.parse_args(argv)
    tasks = [("floor", "")] + ([tuple(t.split(".")) for t in args.tasks] if args.tasks else list(suite.ALL_TASKS))
    print(f"policy: {args.policy}; load average {os.getloadavg()[0]:.2f} at the start")
    print(f"{'task':28s} {'vessels':>7s} {'steps/s wall':>13s} {'steps/s cpu':>12s} {'step/physics':>13s} {'raw':>7s}")
    for domain, task in tasks:
        r = measure(domain, task, args.steps, args.repeats, args.policy)
        flag = "" if r["vessels"] > 1 or r["cpu"] >= TARGET else f"  < target {TARGET:.0f}"
        print(f"{r['task']:28s} {r['vessels']:7d} {r['wall']:13.0f} {r['cpu']:12.0f} {r['ratio']:12.2f}x "
              f"{r['raw']:6.2f}x{flag}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
