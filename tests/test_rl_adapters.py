"""Headless by default, Gymnasium conventions and the PettingZoo adapter (issue 13).

The headless checks run in a subprocess with ``MUJOCO_GL`` and ``DISPLAY`` removed, because this
process's conftest sets ``MUJOCO_GL=egl`` before anything imports mujoco.
"""
import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from usv_mj import suite
from usv_mj.suite import gym as suite_gym
from usv_mj.suite import kernels as suite_kernels

_ROOT = Path(__file__).resolve().parents[1]
_HEADLESS = """
import warnings
warnings.simplefilter("error")  # a GLFWError warning (no DISPLAY) fails the run
import {module}
from usv_mj import suite
env = suite.load("track", "td1", task_kwargs={{"random": 0}})
env.reset()
frame = env.physics.render(48, 64, camera_id="top")
g = __import__("gymnasium").make("usv_mj.suite.gym:usv_mj/track-td1-v0", render_mode="rgb_array")
g.reset(seed=0)
print(frame.shape, frame.std() > 0, g.render().shape, __import__("os").environ["MUJOCO_GL"])
"""


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY",
                                                            "WAYLAND_DISPLAY")}
    return {**env, "PYTHONPATH": str(_ROOT), **extra}


@pytest.mark.parametrize("module", ["usv_mj.suite", "usv_mj.suite.gym"])
def test_suite_renders_headless_without_mujoco_gl(module):
    result = subprocess.run([sys.executable, "-c", _HEADLESS.format(module=module)], env=_clean_env(),
                            capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "GLFW" not in result.stderr
    assert result.stdout.startswith("(48, 64, 3) True (240, 320, 3)")
    assert result.stdout.split()[-1] in ("egl", "osmesa")


def test_a_user_mujoco_gl_is_respected():
    result = subprocess.run([sys.executable, "-c", "import usv_mj.suite, os; print(os.environ['MUJOCO_GL'])"],
                            env=_clean_env(MUJOCO_GL="osmesa"), capture_output=True, text=True, timeout=300,
                            check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "osmesa"


@pytest.mark.parametrize("domain_task", suite.ALL_TASKS, ids=lambda t: ".".join(t))
def test_check_env_passes_without_a_warning(domain_task):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gymnasium.make(suite_gym.env_id(*domain_task), render_mode="rgb_array")
        check_env(env.unwrapped)  # includes the render check
    assert [str(w.message) for w in caught] == []
    assert env.observation_space.dtype == np.float32 and np.all(np.isfinite(env.observation_space.low))
    observation, _ = env.reset(seed=3)
    assert observation.dtype == np.float32 and env.observation_space.contains(observation)
    assert env.render().shape == (240, 320, 3)


def test_observation_bounds_are_physical_where_they_exist():
    env = gymnasium.make(suite_gym.env_id("track", "td1"))
    low, high = env.observation_space.low, env.observation_space.high
    # error (3), velocity (3), heading (2), reference_velocity (3), preview (3 x 3): see suite.common
    np.testing.assert_array_equal(low[2], np.float32(-np.pi))   # heading error, wrapped
    np.testing.assert_array_equal(high[6:8], 1.0)               # [sin psi, cos psi]
    np.testing.assert_array_equal(high[[13, 16, 19]], np.float32(np.pi))  # preview heading errors
    assert high[0] == np.finfo(np.float32).max                 # a position error has no bound


def test_module_prefixed_id_registers_without_an_import():
    code = ("import gymnasium; env = gymnasium.make('usv_mj.suite.gym:usv_mj/track-td1-v0'); "
            "print(env.reset(seed=0)[0].dtype)")
    result = subprocess.run([sys.executable, "-c", code], env=_clean_env(), capture_output=True, text=True,
                            timeout=300, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "float32"


def test_human_render_mode_without_a_display_is_one_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="render_mode='human' needs a display"):
        suite_gym.SuiteEnv("track", "td1", render_mode="human")


def test_formation_passes_pettingzoo_parallel_api_test():
    pettingzoo_test = pytest.importorskip("pettingzoo.test")
    from usv_mj.suite.multiagent import parallel_env
    env = parallel_env("formation", "triangle", task_kwargs={"time_limit": 2.0})  # 20 steps: truncation seen
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pettingzoo_test.parallel_api_test(env, num_cycles=50)
    assert [str(w.message) for w in caught] == []
    assert env.possible_agents == ["usv1", "usv2"]


def test_agent_rewards_average_to_a_reward_close_to_the_task_reward():
    pytest.importorskip("pettingzoo")
    from usv_mj.suite.multiagent import parallel_env
    env = parallel_env("formation", "triangle", task_kwargs={"random": 0})
    observations, _ = env.reset(seed=0)
    rewards = env.step({a: np.zeros(3, np.float32) for a in env.agents})[1]
    assert set(rewards) == {"usv1", "usv2"} and all(0.0 <= r <= 1.0 for r in rewards.values())
    # with zero thrust small_control = 1 for every thruster, so the mean is the task reward exactly
    assert np.mean(list(rewards.values())) == pytest.approx(env.dm_env.task.get_reward(env.dm_env.physics),
                                                            abs=1e-12)
    assert env.observation_space("usv1").contains(observations["usv1"])


def test_a_bare_id_without_an_import_is_gymnasiums_plain_error():
    """Gymnasium >= 1.0 has no plugin loader: the bare id is unknown until usv_mj.suite.gym is
    imported (the README says so; if a Gymnasium release loads plugins again, this fails)."""
    code = ("import gymnasium\ntry:\n    gymnasium.make('usv_mj/track-td1-v0')\n"
            "except gymnasium.error.Error as exc:\n    print(type(exc).__name__)")
    result = subprocess.run([sys.executable, "-c", code], env=_clean_env(), capture_output=True, text=True,
                            timeout=300, check=False)
    assert result.returncode == 0 and result.stdout.strip() == "NamespaceNotFound", result.stderr[-2000:]


@pytest.mark.parametrize("domain_task", suite.ALL_TASKS, ids=lambda t: ".".join(t))
def test_compiled_flatten_is_the_numpy_flatten(domain_task):
    """The gym adapter's observation vector (kernels.flatten_f32) against the numpy formulation
    it replaced, byte for byte, on every task."""
    env = suite_gym.SuiteEnv(*domain_task)
    env.reset(seed=3)
    observation = env.dm_env.step(np.full(env.action_space.shape, 0.2)).observation
    values = tuple(observation.values())
    assert env._flatten(observation).tobytes() == suite_gym._flatten_numpy(values).tobytes()
    env.close()


def test_compiled_flatten_at_float32s_edges():
    """Overflow, infinities, NaN, -0.0, subnormals and ties, and int64, float32 and bool arrays:
    the same bytes as the numpy formulation; a size that the values do not fill is refused."""
    edges = np.array([1e300, -np.inf, np.inf, np.nan, 3.4028235e38 * (1 + 1e-9), -3.4028235e38 * (1 + 1e-7),
                      -0.0, 1e-46, -1e-46, 1.0 + 2.0 ** -30, 16777217.0, -16777219.0]).reshape(3, 4)
    values = (np.linspace(-2.0, 3.0, 6).reshape(2, 3), edges, np.array([16777217, -3], np.int64),
              np.array([1.5, np.nan, 3e38], np.float32), np.array([True, False]))
    size = sum(v.size for v in values)
    assert suite_kernels.flatten_f32(values, size).tobytes() == suite_gym._flatten_numpy(values).tobytes()
    with pytest.raises(ValueError, match="do not fill"):
        suite_kernels.flatten_f32(values, size + 1)
