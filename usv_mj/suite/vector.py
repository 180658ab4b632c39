"""K copies of one suite task behind Gymnasium's vector API, their physics stepped on threads.

    from usv_mj.suite.vector import ThreadedVectorEnv
    envs = ThreadedVectorEnv("track", "td1", num_envs=8, threads=2)
    observations, infos = envs.reset(seed=0)            # copy i is seeded seed + i
    observations, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())

The same contract as ``gymnasium.vector.SyncVectorEnv`` of :class:`usv_mj.suite.gym.SuiteEnv`
copies (next-step autoreset: the step after an episode ends resets that copy and returns its
first observation with reward 0), and bit-identical to it: each copy owns its physics, task and
random state, so the order in which its parts run beside the other copies' changes nothing
(``tests/test_vector.py``). A step is taken in three phases: each copy's Python up to its
physics (the action, the held wind and waves: ``SuiteEnvironment.begin_step``), in turn; the
physics of all copies (``n_sub_steps`` mj_step calls with the compiled hydrodynamics), split
into ``threads`` contiguous shares, each share one compiled call without the GIL
(:func:`usv_mj.suite.kernels.physics_steps`), the first on the calling thread; then each copy's
Python after it (observation, reward), in turn. Two handovers between threads per step, not two
per copy (each is a thread wake-up). If a copy's physics
becomes invalid (dm_control's ``PhysicsError``), the error is raised after every copy's physics
of that step was taken (``SyncVectorEnv`` raises before stepping the copies after it).
``bench/run_all.py`` measures 1 against 2 threads and the physics phase of each (on the README's
shared 2-vCPU machine two threads were slower than one: its Benchmarks section).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import usv_mj.suite.kernels as kernels
from usv_mj.suite.gym import SuiteEnv

__all__ = ["ThreadedVectorEnv"]


class ThreadedVectorEnv(VectorEnv):
    """``num_envs`` copies of ``domain_name``/``task_name``, ``threads`` threads (1: in turn)."""

    def __init__(self, domain_name: str, task_name: str, num_envs: int, *, threads: int = 2,
                 task_kwargs=None, environment_kwargs=None):
        if num_envs < 1 or threads < 1:
            raise ValueError(f"num_envs = {num_envs}, threads = {threads}: expected integers >= 1")
        self.envs = [SuiteEnv(domain_name, task_name, task_kwargs, environment_kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.threads = threads
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**self.envs[0].metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self._pool = ThreadPoolExecutor(threads - 1) if threads > 1 else None
        self._autoreset = np.zeros(num_envs, dtype=bool)
        warnings = self.envs[0].dm_env.physics._warnings  # noqa: SLF001 - dm_control's warning counts
        self._before = np.empty((num_envs, len(warnings)), warnings.dtype)
        self._rose = np.zeros(num_envs, dtype=bool)
        self._bound = None  # _bind's tables for the copies last pending

    def reset(self, *, seed=None, options=None):
        seeds = [None] * self.num_envs if seed is None else (
            [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed))
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset(seed={seed!r}): expected an int or {self.num_envs} seeds")
        results = [env.reset(seed=s, options=options) for env, s in zip(self.envs, seeds)]
        self._autoreset[:] = False
        return np.stack([obs for obs, _ in results]), {}

    def step(self, actions):
        actions = np.asarray(actions)
        results, pending = [None] * self.num_envs, []
        for i, env in enumerate(self.envs):
            if self._autoreset[i]:
                results[i] = (env.reset()[0], 0.0, False, False)
                continue
            time_step = env.dm_env.begin_step(np.asarray(actions[i], dtype=np.float64))
            if time_step is None:
                pending.append(i)
            else:
                results[i] = env.end_step(time_step)[:4]
        self._physics(pending)
        for i in pending:
            env = self.envs[i]
            results[i] = env.end_step(env.dm_env.end_step())[:4]
        obs, rewards, terminated, truncated = (np.array(x) for x in zip(*results))
        self._autoreset = terminated | truncated
        return obs.astype(self.single_observation_space.dtype), rewards.astype(np.float64), terminated, truncated, {}

    def _physics(self, pending) -> None:
        """``physics.step(n_sub_steps)`` of the ``pending`` copies, in ``threads`` compiled calls."""
        if not pending:
            return
        physics, table, shares = self._bind(tuple(pending))
        table[:, 3] = [p.step_path() for p in physics]  # the integrator can be changed between steps
        others = [self._pool.submit(kernels.physics_steps, *share) for share in shares[1:]]
        kernels.physics_steps(*shares[0])
        for future in others:
            future.result()
        for k in np.flatnonzero(self._rose[:len(pending)]):  # rows in the order of pending
            physics[k]._warnings_before[:] = self._before[k]  # noqa: SLF001
            physics[k].invalid_state()

    def _bind(self, pending: tuple):
        """(physics, the (models, datas, nsteps, paths, warning counts) table, each thread's
        arguments of :func:`usv_mj.suite.kernels.physics_steps`) of the ``pending`` copies, kept
        while the same copies are pending and none of their physics was reloaded."""
        bound = self._bound
        if bound is not None and bound[0] == pending and all(p.addresses is a for p, a in zip(*bound[1:3])):
            return bound[1], bound[3], bound[4]
        envs = [self.envs[i].dm_env for i in pending]
        physics = [env.physics for env in envs]
        table = np.array([(*p.addresses, env._n_sub_steps, 0, p.warnings_address[0])  # noqa: SLF001
                          for env, p in zip(envs, physics)], dtype=np.int64)
        n, t = len(pending), min(self.threads, len(pending))
        edges = [k * n // t for k in range(t + 1)]
        stride = physics[0].warnings_address[1]
        shares = [(*(table[a:b, c] for c in range(5)), stride, self._before[a:b], self._rose[a:b])
                  for a, b in zip(edges[:-1], edges[1:])]
        self._bound = (pending, physics, [p.addresses for p in physics], table, shares)
        return physics, table, shares

    def close_extras(self, **kwargs):
        if self._pool is not None:
            self._pool.shutdown()
        for env in self.envs:
            env.close()
