"""Baseline policies for the suite: the simulator's tracking laws behind a thruster allocation.

Each policy reads the task's agent vessels and references (privileged: the true state and the
reference, not the observation), computes a body force tau (n, 3) with a law of
:mod:`usv_mj.controllers` -- optionally fed the FT-DO estimate of :mod:`usv_mj.observers` --
and maps it to normalized thrust by least squares on the thruster configuration matrix
(``HydroCoupling.bmat``), clipped to the ctrlrange (:func:`usv_mj.suite.usv.normalized_thrust`).

    env = suite.load("track", "circle", task_kwargs={"random": 0})
    policy = baselines.make("ftfism_ftdo", env)
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(policy(time_step))

Policies: ``ftfism_ftdo`` (the paper's FTFISM-TTC with FT-DO, Table 2 gains; FT-DO with
10 Hz gains, :data:`usv_mj.suite.common.FTDO_10HZ`), ``backstepping``, ``tsm`` (their
default gains, no observer), ``random`` (uniform in [-1, 1]), ``los_autopilot`` (path tasks: ILOS +
heading autopilot, :class:`LOSAutopilotPolicy`).
"""
from __future__ import annotations

import numpy as np

from usv_mj.registry import CONTROLLERS, OBSERVERS
from usv_mj.suite import common, usv

__all__ = ["LawPolicy", "RandomPolicy", "POLICIES", "make"]


class LawPolicy:
    """A ``controller`` (+ ``observer``) table, built by the registries, as a policy."""

    def __init__(self, env, controller: dict, observer: dict | None = None):
        self.env = env
        agents = env.task.agents
        kw = dict(dt=env.control_timestep(), n=len(agents))
        self.controller = common.build_law(CONTROLLERS, controller, **kw)
        self.observer = common.build_law(OBSERVERS, observer or {"kind": "none"}, **kw)

    def __call__(self, time_step) -> np.ndarray:
        physics, task = self.env.physics, self.env.task
        t = physics.time()
        eta, nu = physics.fleet_state(task.agents)
        ref = task.reference(t)[:, 0]
        if time_step.first():
            self.observer.reset(t, eta, nu)
            self.controller.reset(t, eta, nu, ref)
        applied = np.stack([physics.tau(v) for v in task.agents])
        delta_hat = self.observer.update(t, eta, nu, applied)
        tau = self.controller.compute(t, eta, nu, ref, delta_hat)
        return np.concatenate([usv.normalized_thrust(physics, v, f) for v, f in zip(task.agents, tau)])


class RandomPolicy:
    """Uniform normalized thrust, seeded."""

    def __init__(self, env, seed=None):
        self.spec = env.action_spec()
        self.random = np.random.RandomState(seed)

    def __call__(self, time_step) -> np.ndarray:
        return self.random.uniform(self.spec.minimum, self.spec.maximum, self.spec.shape)


class LOSAutopilotPolicy:
    """Integral LOS on the task's path (:mod:`usv_mj.los`) + the heading autopilot and surge PI
    (:mod:`usv_mj.controllers.autopilot`): tau = [X, 0, N], allocated like the other laws."""

    def __init__(self, env):
        self.env = env
        self.autopilot = common.build_law(CONTROLLERS, {"kind": "autopilot", "layout": "full"},
                                          dt=env.control_timestep(), n=1)

    def __call__(self, time_step) -> np.ndarray:
        from usv_mj.los import LOSGuidance  # noqa: PLC0415
        from usv_mj.suite.path import SPEED  # noqa: PLC0415
        physics, task = self.env.physics, self.env.task
        t = physics.time()
        eta, nu = physics.fleet_state(task.agents)
        if time_step.first():
            self.guidance = LOSGuidance(task.path, lookahead=2.0, speed=SPEED, method="ilos", gain=0.05,
                                        acceptance=1.0)
        self.guidance.observe(t, eta, nu)
        ref = self.guidance.sample(t)[None]
        if time_step.first():
            self.autopilot.reset(t, eta, nu, ref)
        tau = self.autopilot.compute(t, eta, nu, ref, np.zeros((1, 3)))
        return usv.normalized_thrust(physics, task.agents[0], tau[0])


POLICIES = {
    "ftfism_ftdo": lambda env, seed: LawPolicy(env, {"kind": "ftfism"}, common.FTDO_10HZ),
    "backstepping": lambda env, seed: LawPolicy(env, {"kind": "backstepping"}),
    "tsm": lambda env, seed: LawPolicy(env, {"kind": "tsm"}),
    "random": lambda env, seed: RandomPolicy(env, seed),
    "los_autopilot": lambda env, seed: LOSAutopilotPolicy(env),
}


def applies(name: str, env) -> bool:
    """Whether policy ``name`` can drive ``env``'s task (the LOS policy needs a task with a ``path``)."""
    return name != "los_autopilot" or hasattr(env.task, "path")


def make(name: str, env, seed=None):
    """The policy ``name`` (one of :data:`POLICIES`) for ``env``."""
    if name not in POLICIES:
        raise ValueError(f"policy {name!r}: expected one of {', '.join(POLICIES)}")
    return POLICIES[name](env, seed)


def episode_return(env, policy) -> float:
    """Sum of rewards of one episode from ``env.reset()``."""
    time_step = env.reset()
    total = 0.0
    while not time_step.last():
        time_step = env.step(policy(time_step))
        total += time_step.reward
    return total
