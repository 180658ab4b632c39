"""K copies of one suite task behind Gymnasium's vector API, stepped on a thread pool.

    from usv_mj.suite.vector import ThreadedVectorEnv
    envs = ThreadedVectorEnv("track", "td1", num_envs=8, threads=2)
    observations, infos = envs.reset(seed=0)            # copy i is seeded seed + i
    observations, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())

The same contract as ``gymnasium.vector.SyncVectorEnv`` of :class:`usv_mj.suite.gym.SuiteEnv`
copies (next-step autoreset: the step after an episode ends resets that copy and returns its
first observation with reward 0), and bit-identical to it: each copy owns its physics, task and
random state, so the order in which the threads step them changes nothing
(``tests/test_vector.py``). The threads overlap where the GIL is released -- MuJoCo's
``mj_step`` and the hydrodynamic callback (a GIL-free numba cfunc) -- while the task's Python
(observations, reward) runs one copy at a time; ``bench/run_all.py`` measures the gain.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from usv_mj.suite.gym import SuiteEnv

__all__ = ["ThreadedVectorEnv"]


class ThreadedVectorEnv(VectorEnv):
    """``num_envs`` copies of ``domain_name``/``task_name``, ``threads`` worker threads (1: in turn)."""

    def __init__(self, domain_name: str, task_name: str, num_envs: int, *, threads: int = 2,
                 task_kwargs=None, environment_kwargs=None):
        if num_envs < 1 or threads < 1:
            raise ValueError(f"num_envs = {num_envs}, threads = {threads}: expected integers >= 1")
        self.envs = [SuiteEnv(domain_name, task_name, task_kwargs, environment_kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**self.envs[0].metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self._pool = ThreadPoolExecutor(threads) if threads > 1 else None
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def _map(self, fn):
        indices = range(self.num_envs)
        return list(self._pool.map(fn, indices) if self._pool else map(fn, indices))

    def reset(self, *, seed=None, options=None):
        seeds = [None] * self.num_envs if seed is None else (
            [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed))
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset(seed={seed!r}): expected an int or {self.num_envs} seeds")
        results = self._map(lambda i: self.envs[i].reset(seed=seeds[i], options=options))
        self._autoreset[:] = False
        return np.stack([obs for obs, _ in results]), {}

    def step(self, actions):
        actions = np.asarray(actions)

        def one(i):
            if self._autoreset[i]:
                obs, _ = self.envs[i].reset()
                return obs, 0.0, False, False
            return self.envs[i].step(actions[i])[:4]

        results = self._map(one)
        obs, rewards, terminated, truncated = (np.array(x) for x in zip(*results))
        self._autoreset = terminated | truncated
        return obs.astype(self.single_observation_space.dtype), rewards.astype(np.float64), terminated, truncated, {}

    def close_extras(self, **kwargs):
        if self._pool is not None:
            self._pool.shutdown()
        for env in self.envs:
            env.close()
