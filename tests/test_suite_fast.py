"""The suite's per-step Python (usv_mj/suite/common.py, usv_mj/suite/held.py) against the formulation
it replaced, kept here as the reference: every task, a few hundred steps of random actions (across
an episode end), observations, rewards, agent rewards and the state, bit for bit.

The reference is the code before the fast path: ``dm_control.utils.rewards.tolerance`` for the
reward, per-vessel accessors and ``body_errors`` for the observation, per-vessel
``set_normalized_thrust`` and :class:`usv_mj.environment.Environment` for the held inputs.
"""
import collections
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless Mesa EGL

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from dm_control.utils import rewards  # noqa: E402

from usv_mj import suite  # noqa: E402
from usv_mj.environment import Environment  # noqa: E402
from usv_mj.suite import common, formation, kernels, path, usv, waypoints  # noqa: E402

_STEPS = 320  # control steps: past the 30 s episode end of station keeping


# --- the reference: VesselTask's methods as they were ---------------------------------------
def _reference(task, t, ahead=(0,)):
    k = t / task.control_timestep
    step = round(k)
    if abs(k - step) > 1e-6:
        return np.swapaxes(task._table.direct(t + np.asarray(ahead) * task.control_timestep), 0, 1)
    rows = task._table.rows(step, ahead[-1] + 1)
    return np.swapaxes(rows[list(ahead)], 0, 1)


def _tracking_reward(distance, heading_error, action):
    n = len(distance)
    pose = rewards.tolerance(np.concatenate([distance, 2.0 * heading_error]), bounds=(0.0, 0.1), margin=1.0,
                             value_at_margin=0.1)
    small_control = rewards.tolerance(action, margin=1.0, value_at_margin=0.0, sigmoid="quadratic").mean()
    return pose[:n] * (3.0 + pose[n:]) / 4.0 * (4.0 + small_control) / 5.0


def _before_step(self, action, physics):
    action = np.asarray(action, dtype=float).reshape(len(self.agents), 3)
    for vessel, a in zip(self.agents, action):
        physics.set_normalized_thrust(vessel, a)
    self._hold_environment(physics, self._control_dt or 0.0)
    self._applied_tau = np.stack([physics.tau(v) for v in self.agents])
    self._t_before = physics.data.time


def _hold_environment(self, physics, dt):
    if not self.environment:
        return
    eta, nu = physics.fleet_state(physics.vessels)
    if self._held is None:
        every = np.arange(len(eta))
        self._held = Environment(harmonic=[], currents=[(m, every) for m in self.environment if m.effect == "current"],
                                 forces=[(m, every) for m in self.environment if m.effect == "force"])
    self._held.update(physics.data.time, dt, eta, nu, physics.coupling)


def _get_observation(self, physics):
    t = physics.data.time
    eta, nu = physics.fleet_state(self.agents)
    samples = _reference(self, t, self._ahead)
    ref, preview = samples[:, 0], samples[:, 1:, 0]
    c, s = np.cos(eta[:, 2]), np.sin(eta[:, 2])
    obs = collections.OrderedDict()
    obs["error"] = common.body_errors(eta[:, None], ref[:, None, 0])[:, 0]
    obs["velocity"] = nu
    obs["heading"] = np.stack([s, c], -1)
    v = ref[:, 1]
    obs["reference_velocity"] = np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]], -1)
    obs["preview"] = common.body_errors(eta[:, None], preview)
    if self.estimator is not None:
        obs["disturbance"] = self.estimator.delta_hat.copy()
    return obs


def _get_reward(self, physics):
    eta = np.stack([physics.eta(v) for v in self.agents])
    d = eta - _reference(self, physics.data.time)[:, 0, 0]
    distance = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    action = np.concatenate([physics.thrust(v) for v in self.agents]) / self._thrust_scale(physics)
    return float(np.mean(_tracking_reward(distance, np.abs(common.wrap(d[:, 2])), action)))


def _agent_rewards(self, physics):
    eta = np.stack([physics.eta(v) for v in self.agents])
    d = eta - _reference(self, physics.data.time)[:, 0, 0]
    distance = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    action = (np.concatenate([physics.thrust(v) for v in self.agents]) / self._thrust_scale(physics))
    return np.concatenate([_tracking_reward(distance[i:i + 1], np.abs(common.wrap(d[i:i + 1, 2])), a)
                           for i, a in enumerate(action.reshape(len(self.agents), -1))])


# --- the domains' own per-step methods as they were --------------------------------------
def _formation_before_step(self, action, physics):
    t = physics.data.time
    eta, nu = physics.fleet_state(["usv0"])
    delta_hat = self.leader_observer.update(t, eta, nu, physics.tau("usv0")[None])
    tau = self.leader_controller.compute(t, eta, nu, self.leader_reference.sample(t)[None], delta_hat)
    physics.set_normalized_thrust("usv0", usv.normalized_thrust(physics, "usv0", tau[0]))
    common.VesselTask.before_step(self, action, physics)


def _formation_observation(self, physics):
    obs = common.VesselTask.get_observation(self, physics)
    leader = physics.eta("usv0")
    obs["leader"] = np.stack([common.body_errors(physics.eta(v), leader) for v in self.agents])
    return obs


def _waypoints_observation(self, physics):
    obs = common.VesselTask.get_observation(self, physics)
    t = physics.data.time
    k = min(int(np.searchsorted(self.times, t, side="right")), len(self.times) - 1)
    eta = physics.eta("usv0")
    target = np.array([*self.points[k], eta[2]])
    obs["waypoint"] = common.body_errors(eta, target)[None, :2]
    obs["time_to_waypoint"] = np.array([[max(self.times[k] - t, 0.0)]])
    return obs


def _path_observation(self, physics):
    obs = common.VesselTask.get_observation(self, physics)
    eta = physics.eta("usv0")
    k, x_e, y_e = path.nearest_leg(self.path, eta[:2])
    left = self.path.start[-1] - self.path.start[k] - x_e
    obs["path"] = np.array([[y_e, common.wrap(self.path.angle[k] - eta[2]), left]])
    if self.obstacles:
        centres = np.array([[*o.pos, eta[2]] for o in self.obstacles])
        ahead = common.body_errors(eta, centres)[:, :2]
        obs["obstacles"] = ahead[np.argmin(np.hypot(*ahead.T))][None]
    return obs


def _path_reward(self, physics):
    eta, nu = physics.fleet_state(self.agents)
    _, _, y_e = path.nearest_leg(self.path, eta[0, :2])
    track = rewards.tolerance(abs(y_e), bounds=(0.0, 0.1), margin=1.0, value_at_margin=0.1)
    speed = rewards.tolerance(abs(nu[0, 0] - path.SPEED), bounds=(0.0, 0.05), margin=0.3, value_at_margin=0.1)
    touching = self.obstacles and physics.data.ncon > 0
    return 0.0 if touching else float(track * (3.0 + speed) / 4.0)


_REFERENCE = [(common.VesselTask, {"before_step": _before_step, "_hold_environment": _hold_environment,
                                   "get_observation": _get_observation, "get_reward": _get_reward,
                                   "agent_rewards": _agent_rewards}),
              (formation.Formation, {"before_step": _formation_before_step, "get_observation": _formation_observation}),
              (waypoints.Waypoints, {"get_observation": _waypoints_observation}),
              (path.PathFollowing, {"get_observation": _path_observation, "get_reward": _path_reward})]


def _record(domain, task, seed):
    env = suite.load(domain, task, task_kwargs={"random": seed})
    actions = np.random.RandomState(seed).uniform(-1.0, 1.0, (_STEPS, *env.action_spec().shape))
    actions[::7] = 0.0  # zero actions too (the benchmark's policy)
    out, time_step = [], env.reset()
    for action in actions:
        if time_step.last():
            time_step = env.reset()
        time_step = env.step(action)
        out.append((time_step.reward, dict(time_step.observation), env.task.agent_rewards(env.physics),
                    env.physics.data.qpos.copy(), env.physics.data.qvel.copy(), env.physics.data.ctrl.copy()))
    return out


@pytest.mark.parametrize("domain_task", suite.ALL_TASKS, ids=lambda t: ".".join(t))
def test_fast_step_is_the_reference_bit_for_bit(domain_task, monkeypatch):
    fast = _record(*domain_task, seed=3)
    with monkeypatch.context() as patch:
        for cls, methods in _REFERENCE:
            for name, method in methods.items():
                patch.setattr(cls, name, method)
        reference = _record(*domain_task, seed=3)
    assert len(fast) == len(reference) == _STEPS
    for k, (got, want) in enumerate(zip(fast, reference)):
        assert (got[0] is None) == (want[0] is None) and (got[0] is None or got[0] == want[0]), k
        assert list(got[1]) == list(want[1]), k
        for key in want[1]:
            assert got[1][key].shape == want[1][key].shape and np.array_equal(got[1][key], want[1][key]), (k, key)
        for a, b in zip(got[2:], want[2:]):
            assert np.array_equal(a, b), k


def test_tracking_reward_is_tolerance_bit_for_bit():
    rng = np.random.default_rng(0)
    for n in (1, 2, 3):
        distance = np.concatenate([[0.0, 0.1, 1.1], np.nextafter(0.1, 1.0) * np.ones(1), rng.exponential(0.5, 40)])
        heading = np.concatenate([[0.0, 0.05, 0.55], np.nextafter(0.05, 1.0) * np.ones(1), rng.exponential(0.3, 40)])
        action = np.concatenate([[0.0, -0.0, 1.0, -1.0, 0.999999], rng.uniform(-1.0, 1.0, 43)])
        for i in range(0, len(distance) - n, n):
            d, h, a = distance[i:i + n], heading[i:i + n], action[3 * i % 40:3 * i % 40 + 3 * n]
            assert np.array_equal(common.tracking_reward(d, h, a), _tracking_reward(d, h, a))


@pytest.mark.parametrize("domain_task", [("station_keeping", "calm"), ("station_keeping", "rough"),
                                         ("path", "los_course"), ("path", "harbour")], ids=lambda t: ".".join(t))
def test_held_inputs_run_compiled(domain_task):
    """The tasks with a current, wind or waves take the compiled held inputs (the comparison above
    covers them), and those are the Python ones of the same step."""
    env = suite.load(*domain_task, task_kwargs={"random": 1})
    env.reset()
    task, physics = env.task, env.physics
    assert task._fields is not None
    kinds = {type(m).__name__ for m in task.environment}
    assert kinds == ({"Current", "Wind", "Waves"} if domain_task[1] == "rough" else {"Current"})
    env.step(np.zeros(env.action_spec().shape))
    task._hold_environment(physics, 0.1)
    held = physics.coupling.current.copy(), physics.coupling.external_force.copy()
    _hold_environment(task, physics, 0.1)  # the Python Environment.update at the same instant
    assert np.array_equal(held[0], physics.coupling.current) and np.array_equal(held[1], physics.coupling.external_force)
    assert np.any(held[0] != 0.0) and (domain_task[1] != "rough" or np.all(held[1] != 0.0))


def test_held_waves_stay_compiled_for_one_vessel_only():
    """held.update's waves are one dot product per vessel: numpy's (n, K) @ (K,) for n >= 2 vessels
    is another product (BLAS dgemv), so a sea on several vessels takes Environment.update instead."""
    from usv_mj.suite import held
    env = suite.load("station_keeping", "rough", task_kwargs={"random": 1})
    env.reset()
    models = env.task.environment
    assert held.held_fields(models, 1) is not None and held.held_fields(models, 2) is None
    without_sea = [m for m in models if type(m).__name__ != "Waves"]
    assert held.held_fields(without_sea, 2) is not None


def test_scalar_tolerance_and_leg_kernels_bit_for_bit():
    """gaussian_tolerance is rewards.tolerance of a number (numpy float64 or float; numpy's scalar
    power differs from x * x in the last bit at some x), the compiled nearest_leg and body_errors
    are path.nearest_leg and common.body_errors, at many random points."""
    rng = np.random.default_rng(5)
    for x in np.concatenate([[0.0, 0.05, 0.1, 2.394683431770644], rng.exponential(1.0, 3000)]):
        for upper, margin in ((0.1, 1.0), (0.05, 0.3)):
            want = rewards.tolerance(x, bounds=(0.0, upper), margin=margin, value_at_margin=0.1)
            assert common.gaussian_tolerance(x, upper, margin) == want
            assert common.gaussian_tolerance(float(x), upper, margin) == want
    course = path.los.polyline(np.cumsum(rng.uniform(-3.0, 6.0, (6, 2)), axis=0))
    for xy in rng.uniform(-10.0, 20.0, (2000, 2)):
        k, x_e, y_e = path.nearest_leg(course, xy)
        assert kernels.nearest_leg(course.points, course.angle, course.length, xy[0], xy[1]) == (k, x_e, y_e)
    for eta in rng.uniform(-20.0, 20.0, (500, 3)):
        samples = rng.uniform(-20.0, 20.0, (4, 3))
        got = kernels.body_errors(eta, np.arange(3), samples, 3)[0]
        assert np.array_equal(got, common.body_errors(eta, samples))
        assert np.array_equal(kernels.body_errors(eta, np.arange(3), samples[:, :2], 2)[0], got[:, :2])
