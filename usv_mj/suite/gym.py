"""Gymnasium adapter: every suite task as a ``gymnasium.Env``, registered on import.

    import gymnasium
    import usv_mj.suite.gym  # registers usv_mj/<domain>-<task>-v0 for every task in ALL_TASKS
    env = gymnasium.make("usv_mj/track-td1-v0")
    observation, info = env.reset(seed=0)

A native adapter (no Shimmy): observations are the task's OrderedDict flattened in key order
into one float64 Box; actions a float32 Box [-1, 1]^k (normalized thrust). ``reset(seed=s)``
reseeds the task's ``random``, so the episode is the same as ``suite.load(..., task_kwargs=
{"random": s})``. The dm_control time limit ends an episode as ``truncated``; the tasks have no
terminal states. ``render_mode="rgb_array"`` renders ``camera`` ("top" or "chase").
"""
from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from usv_mj import suite

__all__ = ["SuiteEnv", "env_id", "register_all"]


def env_id(domain_name: str, task_name: str) -> str:
    return f"usv_mj/{domain_name}-{task_name}-v0"


class SuiteEnv(gymnasium.Env):
    """One suite task behind the Gymnasium API."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, domain_name: str, task_name: str, task_kwargs=None, environment_kwargs=None,
                 render_mode=None, camera="top", width=320, height=240):
        self._env = suite.load(domain_name, task_name, task_kwargs, environment_kwargs)
        self.render_mode, self.camera, self.width, self.height = render_mode, camera, width, height
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._env.control_timestep())}
        size = sum(int(np.prod(s.shape)) for s in self._env.observation_spec().values())
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float64)
        action = self._env.action_spec()
        self.action_space = spaces.Box(action.minimum.astype(np.float32) * np.ones(action.shape, np.float32),
                                       action.maximum.astype(np.float32) * np.ones(action.shape, np.float32),
                                       action.shape, np.float32)

    @property
    def dm_env(self):
        """The wrapped ``dm_control.rl.control.Environment``."""
        return self._env

    def _flatten(self, observation) -> np.ndarray:
        return np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in observation.values()])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.task._random = np.random.RandomState(seed)  # noqa: SLF001 - base.Task's random
        time_step = self._env.reset()
        return self._flatten(time_step.observation), {}

    def step(self, action):
        time_step = self._env.step(np.asarray(action, dtype=np.float64))
        terminated = bool(time_step.last() and time_step.discount == 0.0)
        truncated = bool(time_step.last() and not terminated)
        return self._flatten(time_step.observation), float(time_step.reward), terminated, truncated, {}

    def render(self):
        if self.render_mode == "rgb_array":
            return self._env.physics.render(self.height, self.width, camera_id=self.camera)
        return None


def register_all() -> list[str]:
    """Register every task of ``suite.ALL_TASKS`` (idempotent); returns the ids."""
    ids = []
    for domain_name, task_name in suite.ALL_TASKS:
        name = env_id(domain_name, task_name)
        if name not in gymnasium.registry:
            gymnasium.register(name, entry_point=SuiteEnv,
                               kwargs={"domain_name": domain_name, "task_name": task_name})
        ids.append(name)
    return ids


ENV_IDS = register_all()
