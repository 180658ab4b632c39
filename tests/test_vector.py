"""The threaded vector environment is bit-identical to stepping the copies one after another."""
import gymnasium
import numpy as np

from usv_mj.suite.gym import SuiteEnv
from usv_mj.suite.vector import ThreadedVectorEnv


def _rollout(envs, steps, seed=3):
    obs, _ = envs.reset(seed=seed)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *envs.action_space.shape)).astype(np.float32)
    out = [obs]
    for action in actions:
        obs, reward, terminated, truncated, _ = envs.step(action)
        out += [obs, reward, terminated, truncated]
    envs.close()
    return out


def test_two_threads_match_gymnasiums_sync_vector_env_bit_for_bit():
    sync = gymnasium.vector.SyncVectorEnv([lambda: SuiteEnv("track", "td1") for _ in range(3)])
    expected = _rollout(sync, 40)
    got = _rollout(ThreadedVectorEnv("track", "td1", 3, threads=2), 40)
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_an_ended_episode_resets_on_the_next_step_like_sync():
    envs = ThreadedVectorEnv("formation", "triangle", 2, threads=2, task_kwargs={"time_limit": 0.5})
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: SuiteEnv("formation", "triangle", task_kwargs={"time_limit": 0.5}) for _ in range(2)])
    got, expected = _rollout(envs, 12), _rollout(sync, 12)
    assert any(np.any(x) for x in got[4::4])  # some episode was truncated within 12 steps
    for a, b in zip(got, expected):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
