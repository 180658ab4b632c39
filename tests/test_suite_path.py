"""The path domain: its reward reads the cross-track error and obstacle contact; the ILOS +
autopilot baseline follows the path (the suite-wide invariants are in tests/test_suite.py)."""
import mujoco
import numpy as np
import pytest

from usv_mj import suite
from usv_mj.suite import baselines
from usv_mj.suite.path import SPEED, nearest_leg


def test_reward_is_one_on_the_path_at_speed_and_zero_on_a_pier():
    env = suite.load("path", "harbour", task_kwargs={"random": 0})
    env.reset()
    physics, task = env.physics, env.task
    physics.set_pose("usv0", np.array([2.0, 0.0, 0.0]), np.array([SPEED, 0.0, 0.0]))
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    assert task.get_reward(physics) == pytest.approx(1.0)
    assert nearest_leg(task.path, (2.0, 0.5))[2] == pytest.approx(0.5)     # y_e > 0: port of the first leg
    physics.set_pose("usv0", np.array([4.0, 1.75, 0.0]), np.array([SPEED, 0.0, 0.0]))  # hull into the north pier
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    assert physics.data.ncon > 0 and task.get_reward(physics) == 0.0


def test_the_los_baseline_follows_the_course_better_than_random():
    def episode(policy):   # the same episode (random = 0) for each policy
        env = suite.load("path", "los_course", task_kwargs={"random": 0})
        return baselines.episode_return(env, baselines.make(policy, env, seed=0))
    los, rand = episode("los_autopilot"), episode("random")
    assert los > 0.75 * 600 and los > 2 * rand      # measured 485 and 147 of at most 600
