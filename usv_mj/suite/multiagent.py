"""PettingZoo adapter: a multi-vessel suite task as a ``pettingzoo.ParallelEnv``, one agent per vessel.

    from usv_mj.suite.multiagent import parallel_env
    env = parallel_env("formation", "triangle")
    observations, infos = env.reset(seed=0)
    observations, rewards, terminations, truncations, infos = env.step(
        {agent: env.action_space(agent).sample() for agent in env.agents})

The agents are the vessels the task's action drives (``formation.triangle``: the followers
``usv1``, ``usv2``; the leader ``usv0`` is steered by the task's own FTFISM law). Each agent acts
with its own 3 normalized thrusts (float32 Box [-1, 1]^3) and observes its row of every
observation key (the task's OrderedDict has a leading axis over agents), flattened into a
float32 Box with the bounds of :func:`usv_mj.suite.gym.observation_bounds`. Its reward is its
own tracking reward (:meth:`usv_mj.suite.common.VesselTask.agent_rewards`; their mean is the
single-agent reward). All agents are truncated together at the dm_control time limit.
``render_mode="rgb_array"`` renders the ``top`` camera offscreen.
"""
from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from usv_mj import suite
from usv_mj.suite.gym import _BIG, observation_bounds

__all__ = ["UsvParallelEnv", "parallel_env", "MULTI_AGENT_TASKS"]

MULTI_AGENT_TASKS = (("formation", "triangle"),)


def parallel_env(domain_name: str = "formation", task_name: str = "triangle", **kwargs) -> "UsvParallelEnv":
    """PettingZoo's factory convention: the task as a ParallelEnv (kwargs: see the class)."""
    return UsvParallelEnv(domain_name, task_name, **kwargs)


class UsvParallelEnv(ParallelEnv):
    """Every vessel the suite task drives as one agent acting at once with the others."""

    metadata = {"name": "usv_mj_formation_v0", "render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, domain_name: str, task_name: str, task_kwargs=None, render_mode=None,
                 width=320, height=240):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: expected None or 'rgb_array'")
        self._env = suite.load(domain_name, task_name, task_kwargs)
        self.render_mode, self.width, self.height = render_mode, width, height
        self.possible_agents = list(self._env.task.agents)
        self.agents = []
        self.metadata = {**self.metadata, "name": f"usv_mj_{domain_name}_{task_name}_v0",
                         "render_fps": round(1.0 / self._env.control_timestep())}
        row_spec = {k: _Row(s.shape[1:]) for k, s in self._env.observation_spec().items()}
        low, high = observation_bounds(row_spec)
        self._observation_space = spaces.Box(low, high, low.shape, np.float32)
        self._action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._action_space

    @property
    def dm_env(self):
        """The wrapped ``dm_control.rl.control.Environment``."""
        return self._env

    def _observations(self, observation) -> dict:
        rows = [np.concatenate([np.asarray(v, np.float64)[i].ravel() for v in observation.values()])
                for i in range(len(self.possible_agents))]
        return {a: np.clip(r, -_BIG, _BIG).astype(np.float32) for a, r in zip(self.possible_agents, rows)}

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._env.task._random = np.random.RandomState(seed)  # noqa: SLF001 - base.Task's random
        time_step = self._env.reset()
        self.agents = list(self.possible_agents)
        return self._observations(time_step.observation), {a: {} for a in self.agents}

    def step(self, actions):
        action = np.concatenate([np.asarray(actions.get(a, np.zeros(3)), np.float64) for a in self.possible_agents])
        time_step = self._env.step(action)
        rewards = self._env.task.agent_rewards(self._env.physics)
        done = time_step.last()
        terminated = done and time_step.discount == 0.0
        agents = self.agents
        observations = {a: o for a, o in self._observations(time_step.observation).items() if a in agents}
        result = (observations, {a: float(r) for a, r in zip(self.possible_agents, rewards) if a in agents},
                  {a: bool(terminated) for a in agents}, {a: bool(done and not terminated) for a in agents},
                  {a: {} for a in agents})
        if done:
            self.agents = []
        return result

    def render(self):
        if self.render_mode == "rgb_array":
            return self._env.physics.render(self.height, self.width, camera_id="top")
        return None

    def close(self):
        pass

    def state(self) -> np.ndarray:
        """Every vessel's [eta, nu] (n_vessels, 6) flattened: the global state."""
        physics = self._env.physics
        eta, nu = physics.fleet_state(physics.vessels)
        return np.concatenate([eta, nu], axis=1).ravel().astype(np.float32)


class _Row:
    """The shape of one agent's row of an observation key (what observation_bounds reads)."""

    def __init__(self, shape):
        self.shape = tuple(shape)
