"""Gymnasium adapter: every suite task as a ``gymnasium.Env``.

    import gymnasium
    env = gymnasium.make("usv_mj.suite.gym:usv_mj/track-td1-v0")  # imports this module itself
    observation, info = env.reset(seed=0)

Registration: importing this module registers ``usv_mj/<domain>-<task>-v0`` for every task in
``suite.ALL_TASKS`` (string entry points: nothing is built until ``make``). Gymnasium >= 1.0
has no plugin loader (``gymnasium.envs.registration._find_spec`` imports a module only for the
``"module:id"`` form; nothing reads a ``gymnasium.envs`` entry-point group), so the id needs
either this import or the ``"module:id"`` form above.

A native adapter (no Shimmy): observations are the task's OrderedDict flattened in key order
into one float32 Box whose bounds are physical where they exist (wrapped angle errors in
[-pi, pi], ``heading`` = [sin, cos] in [-1, 1], ``time_to_waypoint`` >= 0) and the largest
float32 elsewhere (positions, speeds: the observation is clipped to it); actions a float32 Box
[-1, 1]^k (normalized thrust). ``reset(seed=s)`` reseeds the task's ``random``, so the episode
is the same as ``suite.load(..., task_kwargs={"random": s})``. The dm_control time limit ends
an episode as ``truncated``; the tasks have no terminal states.

Rendering: ``render_mode="rgb_array"`` renders ``camera`` ("top" or "chase") offscreen
(headless: the suite chooses EGL/OSMesa on import); ``"human"`` shows the simulation in
MuJoCo's passive viewer, synchronised at every step (needs a display: without one it is left
out of ``metadata["render_modes"]`` and asking for it raises a one-line ``RuntimeError``).
"""
from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from usv_mj import suite
from usv_mj.rendering import backend
import usv_mj.suite.kernels as kernels

__all__ = ["SuiteEnv", "env_id", "register_all", "observation_bounds"]

_BIG = float(np.finfo(np.float32).max)  # "no physical bound": finite, so check_env accepts the Box
_ANGLE_LAST = ("error", "preview", "leader")  # keys whose last column is a wrapped angle [rad]


def _flatten_numpy(values) -> np.ndarray:
    """The observation values raveled as float64, clipped to float32's largest, as float32."""
    flat = np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in values])
    return np.clip(flat, -_BIG, _BIG).astype(np.float32)


def env_id(domain_name: str, task_name: str) -> str:
    return f"usv_mj/{domain_name}-{task_name}-v0"


def observation_bounds(observation_spec) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 over the flattened observation, from each key's physical range."""
    lows, highs = [], []
    for key, spec in observation_spec.items():
        low, high = np.full(spec.shape, -_BIG, np.float32), np.full(spec.shape, _BIG, np.float32)
        if key in _ANGLE_LAST and spec.shape[-1] == 3:
            low[..., 2], high[..., 2] = -np.pi, np.pi
        elif key == "heading":
            low[:], high[:] = -1.0, 1.0
        elif key == "time_to_waypoint":
            low[:] = 0.0
        lows.append(low.ravel())
        highs.append(high.ravel())
    return np.concatenate(lows), np.concatenate(highs)


class SuiteEnv(gymnasium.Env):
    """One suite task behind the Gymnasium API."""

    # "human" is offered where it can work (a display), so check_env's render check passes headless
    metadata = {"render_modes": ["rgb_array", "human"] if backend.has_display() else ["rgb_array"],
                "render_fps": 10}

    def __init__(self, domain_name: str, task_name: str, task_kwargs=None, environment_kwargs=None,
                 render_mode=None, camera="top", width=320, height=240):
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode={render_mode!r}: expected 'rgb_array' or 'human'")
        if render_mode == "human" and not backend.has_display():
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set); "
                               "use render_mode='rgb_array' to get frames headless")
        self._env = suite.load(domain_name, task_name, task_kwargs, environment_kwargs)
        self.render_mode, self.camera, self.width, self.height = render_mode, camera, width, height
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._env.control_timestep())}
        low, high = observation_bounds(self._env.observation_spec())
        self.observation_space = spaces.Box(low, high, low.shape, np.float32)
        self._size = low.shape[0]
        action = self._env.action_spec()
        self.action_space = spaces.Box(action.minimum.astype(np.float32) * np.ones(action.shape, np.float32),
                                       action.maximum.astype(np.float32) * np.ones(action.shape, np.float32),
                                       action.shape, np.float32)
        self._viewer = None

    @property
    def dm_env(self):
        """The wrapped ``dm_control.rl.control.Environment``."""
        return self._env

    def _flatten(self, observation) -> np.ndarray:
        """The observation as one float32 vector: every value as float64, raveled in key order,
        clipped to float32's largest; one compiled call when the values are arrays of at least
        one dimension (every task's are; ``python bench/bench_gym.py`` times the step both ways)."""
        values = tuple(observation.values())
        if all(type(v) is np.ndarray and v.ndim for v in values):
            return kernels.flatten_f32(values, self._size)
        return _flatten_numpy(values)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.task._random = np.random.RandomState(seed)  # noqa: SLF001 - base.Task's random
        time_step = self._env.reset()
        if self.render_mode == "human":
            self.render()
        return self._flatten(time_step.observation), {}

    def step(self, action):
        return self.end_step(self._env.step(np.asarray(action, dtype=np.float64)))

    def end_step(self, time_step):
        """Gymnasium's step tuple of a dm_control TimeStep (rendering it in "human" mode)."""
        terminated = bool(time_step.last() and time_step.discount == 0.0)
        truncated = bool(time_step.last() and not terminated)
        if self.render_mode == "human":
            self.render()
        return self._flatten(time_step.observation), float(time_step.reward), terminated, truncated, {}

    def render(self):
        if self.render_mode == "rgb_array":
            return self._env.physics.render(self.height, self.width, camera_id=self.camera)
        if self.render_mode == "human":
            if self._viewer is None:
                from usv_mj.rendering import viewer as passive
                physics = self._env.physics
                self._viewer = passive.open_passive(physics.model.ptr, physics.data.ptr)
            self._viewer[0].sync()
        return None

    def close(self):
        if self._viewer is not None:  # joined, not just closed: usv_mj.rendering.viewer says why
            from usv_mj.rendering import viewer as passive
            passive.close(*self._viewer)
            self._viewer = None


def register_all() -> list[str]:
    """Register every task of ``suite.ALL_TASKS`` (idempotent); returns the ids."""
    ids = []
    for domain_name, task_name in suite.ALL_TASKS:
        name = env_id(domain_name, task_name)
        if name not in gymnasium.registry:
            gymnasium.register(name, entry_point="usv_mj.suite.gym:SuiteEnv",
                               kwargs={"domain_name": domain_name, "task_name": task_name})
        ids.append(name)
    return ids


ENV_IDS = register_all()
