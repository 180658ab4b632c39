"""The suite's one-call step paths against the task's own methods, bit for bit: ``SuiteEnvironment``
steps by ``reward_and_observation`` (the base task's reward and observation in one kernel), the
formation leader's period in one kernel (usv_mj/suite/leader.py), the held current alone by
``held.update_current``, the path reward's tolerances up to numpy's exp. tests/test_suite_fast.py
compares whole episodes of every task against the formulation before the fast paths.
"""
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless Mesa EGL

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from usv_mj import suite  # noqa: E402
from usv_mj.suite import common, held, kernels, leader  # noqa: E402

def _equal(a, b):
    assert list(a) == list(b)
    for key in a:
        assert a[key].shape == b[key].shape and np.array_equal(a[key], b[key]), key


@pytest.mark.parametrize("domain_task", suite.ALL_TASKS, ids=lambda t: ".".join(t))
def test_reward_and_observation_is_the_two_methods(domain_task, monkeypatch):
    """At every step of random actions (an episode end included for the short tasks), the one
    call gives get_reward's and get_observation's bits, and the environment steps by it (the
    fused kernel runs for the tasks that keep the base reward and observation)."""
    env = suite.load(*domain_task, task_kwargs={"random": 2})
    task, physics = env.task, env.physics
    calls = []
    for name in ("observe_reward", "path_step", "waypoint_step"):
        monkeypatch.setattr(kernels, name, lambda *a, _f=getattr(kernels, name): calls.append(1) or _f(*a))
    rng = np.random.RandomState(2)
    time_step = env.reset()
    for k in range(40):
        if time_step.last():
            time_step = env.reset()
        action = rng.uniform(-1.0, 1.0, env.action_spec().shape) * (k % 5 != 0)
        time_step = env.step(action)
        reward, observation = task.get_reward(physics), task.get_observation(physics)
        assert time_step.reward == reward
        _equal(time_step.observation, observation)
        got = task.reward_and_observation(physics)
        assert got[0] == reward
        _equal(got[1], observation)
    assert len(calls) == 80  # every task: the base kernel, or its domain's (kernels.path_step, waypoint_step)


def test_a_patched_method_is_what_the_environment_steps_by(monkeypatch):
    """A reward or observation method replaced on the class (a subclass, a test's reference)
    is called, not the fused kernel."""
    env = suite.load("track", "td1", task_kwargs={"random": 0})
    env.reset()
    monkeypatch.setattr(common.VesselTask, "get_reward", lambda self, physics: 0.25)
    assert env.step(np.zeros(3)).reward == 0.25


def test_compiled_leader_and_held_current_are_taken():
    env = suite.load("formation", "triangle", task_kwargs={"random": 0})
    env.reset()
    env.step(np.zeros(6))
    assert env.task._leader[1] is not None  # leader.leader_step's arguments: the compiled period
    for domain, task in (("station_keeping", "calm"), ("path", "los_course")):
        env = suite.load(domain, task, task_kwargs={"random": 0})
        env.reset()
        env.step(np.zeros(3))
        assert env.task._held_call[3] is True  # held.update_current
    env = suite.load("station_keeping", "rough", task_kwargs={"random": 0})
    env.reset()
    env.step(np.zeros(3))
    assert env.task._held_call[3] is False  # held.update


def test_circle_row_is_the_circle_sample():
    rng = np.random.default_rng(4)
    out = np.empty((3, 3))
    for radius, speed, phase, cx, cy in zip(rng.uniform(0.5, 9.0, 200), rng.choice([-1, 1], 200) * rng.uniform(0.1, 2, 200),
                                           rng.uniform(-4, 4, 200), rng.uniform(-9, 9, 200), rng.uniform(-9, 9, 200)):
        reference = leader.guidance.Circle(radius=radius, speed=speed, center=(cx, cy), phase=phase)
        for t in (0.0, 0.1, *rng.uniform(0.0, 600.0, 5)):
            leader.circle_row(t, radius, speed, phase, cx, cy, out)
            assert np.array_equal(out, reference.sample(t))


def test_tolerance_exponent_is_gaussian_tolerance():
    """np.exp of the kernel's exponent is common.gaussian_tolerance (which test_suite_fast.py
    checks against rewards.tolerance) at many numbers, both bounds of the path reward."""
    rng = np.random.default_rng(6)
    for x in np.concatenate([[0.0, 0.05, 0.1, 0.35, 2.394683431770644], rng.exponential(1.0, 3000)]):
        for upper, margin in ((0.1, 1.0), (0.05, 0.3)):
            inside, exponent = kernels._tolerance_exponent(float(x), upper, margin, common.POSE_SCALE_ARG, 2.0)
            assert (1.0 if inside else float(np.exp(exponent))) == common.gaussian_tolerance(float(x), upper, margin)


def _python_estimate(self, physics):
    eta, nu = physics.fleet_state(self.agents)
    self.estimator.update(physics.data.time, eta, nu, self._applied_tau)


def _run(domain, task, steps=120, **task_kwargs):
    env = suite.load(domain, task, task_kwargs={"random": 5, **task_kwargs})
    rng = np.random.RandomState(5)
    out, time_step = [], env.reset()
    for _ in range(steps):
        if time_step.last():
            time_step = env.reset()
        time_step = env.step(rng.uniform(-1.0, 1.0, env.action_spec().shape))
        out.append((time_step.reward, time_step.observation["disturbance"].copy(), env.physics.data.qpos.copy(),
                    env.physics.data.ctrl.copy()))
    return out


@pytest.mark.parametrize("domain_task", [("station_keeping", "rough"), ("track", "td2"), ("formation", "triangle")],
                         ids=lambda t: ".".join(t))
def test_compiled_estimate_is_the_observer_update(domain_task, monkeypatch):
    """after_step's FT-DO update in one kernel (kernels.estimate) is ``estimator.update`` on
    ``fleet_state``: the same disturbance estimates, rewards and states over an episode end."""
    fast = _run(*domain_task, disturbance_estimate=True)
    monkeypatch.setattr(common.VesselTask, "_estimate", _python_estimate)
    reference = _run(*domain_task, disturbance_estimate=True)
    for got, want in zip(fast, reference):
        assert got[0] == want[0] and all(np.array_equal(a, b) for a, b in zip(got[1:], want[1:]))
