"""Formation: the agent steers two followers into a triangle behind a controlled leader.

``triangle``: three CyberShip II on thrusters. The leader ``usv0`` tracks a 4 m circle at
0.25 m/s with the paper's law, FTFISM-TTC with the FT-DO estimate (:mod:`usv_mj.controllers`,
:mod:`usv_mj.observers`), its force allocated to its thrusters by least squares with clipping.
The action drives the followers ``usv1``, ``usv2``, whose references are the leader's reference
shifted in the world frame (the paper's scheme) by the slots of
``usv_mj.formation.shape_offsets("triangle", 2, spacing=2 m)`` (an equilateral triangle of
side 2 m behind the leader: (-1.73, +-1) m). Every hull feels a small analytic sinusoidal
disturbance (as in ``station_keeping.calm``). Extra observation: ``leader``, the leader's pose in
each follower's body frame (and with ``disturbance_estimate=True`` the followers' FT-DO
estimates). The reward is the mean of the followers' tracking rewards.
"""
from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from usv_mj import guidance
from usv_mj import hydrodynamics as hd
from usv_mj.registry import CONTROLLERS
from usv_mj.environment import analytic
from usv_mj.formation import shape_offsets
from usv_mj.suite import common, kernels, leader, usv

_DEFAULT_TIME_LIMIT = 40.0  # s
_CONTROL_TIMESTEP = 0.1     # s: 10 RK4 physics steps of 0.01 s
_SPACING = 2.0              # m
_SINUSOID = np.array([0.01, 0.01, 0.005])  # m/s^2, m/s^2, rad/s^2

SUITE = containers.TaggedTasks()


@SUITE.add("benchmarking")
def triangle(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """Two agent-driven followers in a triangle behind an FTFISM + FT-DO leader."""
    physics = usv.Physics.for_fleet(3)
    task = Formation(estimator=common.ftdo(2, _CONTROL_TIMESTEP) if disturbance_estimate else None, random=random)
    return common.environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP,
                           environment_kwargs=environment_kwargs)


class Formation(common.VesselTask):
    """Followers ``usv1``, ``usv2`` hold triangle slots behind the leader ``usv0``."""

    def __init__(self, *, estimator=None, random=None):
        super().__init__(["usv1", "usv2"], control_timestep=_CONTROL_TIMESTEP, estimator=estimator, random=random)
        self.leader_controller = common.build_law(CONTROLLERS, {"kind": "ftfism"}, dt=_CONTROL_TIMESTEP, n=1)
        self.leader_observer = common.ftdo(1, _CONTROL_TIMESTEP)
        self.leader_reference = None
        self.offsets = shape_offsets("triangle", 2, _SPACING)
        self._leader = None  # ((physics, data, reference, observer, law), leader.leader_step's arguments or None)

    def initialize_episode(self, physics):
        phase = self.random.uniform(-np.pi, np.pi)
        self.leader_reference = guidance.Circle(radius=4.0, speed=0.25, phase=phase)
        self.references = [guidance.Offset(self.leader_reference, o) for o in self.offsets]
        physics.set_disturbance([analytic.sinusoids(_SINUSOID, 2 * np.pi / self.random.uniform(10.0, 30.0, 3),
                                                    self.random.uniform(-np.pi, np.pi, 3)) for _ in range(3)])
        leader = self.leader_reference.sample(0.0)
        eta = leader[0] + self.random.uniform(-1.0, 1.0, 3) * [0.3, 0.3, 0.1]
        physics.set_pose("usv0", eta, hd.rotation(eta[2]).T @ leader[1])
        common.start_near_reference(physics, self, np.array([0.5, 0.5, 0.3]), np.array([0.05, 0.05, 0.05]))
        eta, nu = physics.fleet_state(["usv0"])
        self.leader_observer.reset(0.0, eta, nu)
        self.leader_controller.reset(0.0, eta, nu, self.leader_reference.sample(0.0)[None])
        super().initialize_episode(physics)

    def before_step(self, action, physics):
        key = (physics, physics.data, self.leader_reference, self.leader_observer, self.leader_controller)
        bound = self._leader
        if bound is None or any(a is not b for a, b in zip(bound[0], key)):
            bound = self._leader = (key, leader.bind(self, physics))
        if bound[1] is not None:  # the period below in one compiled call
            leader.leader_step(physics.time(), *bound[1])
            return super().before_step(action, physics)
        t = physics.time()
        eta, nu = physics.fleet_state(["usv0"])
        delta_hat = self.leader_observer.update(t, eta, nu, physics.tau("usv0")[None])
        tau = self.leader_controller.compute(t, eta, nu, self.leader_reference.sample(t)[None], delta_hat)
        physics.set_allocated_thrust("usv0", tau[0])  # usv.normalized_thrust, compiled
        super().before_step(action, physics)

    def _observe_more(self, physics, obs):
        qpos_index = physics.agent_arrays(self.agents)[0]  # body_errors(eta_i, leader) per agent
        obs["leader"] = kernels.body_errors(physics.data.qpos, qpos_index, physics.eta("usv0")[None], 3)[:, 0]
