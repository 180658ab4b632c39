"""Waypoints: reach time-stamped waypoints with one CyberShip II on thrusters.

``course``: five waypoints 8 s apart, each 1.5-2.5 m from the last within +-60 deg of the
previous leg's direction (random course through ``self.random``), starting at the origin. The
reference is the clamped cubic spline through them (``guidance.Waypoints``: zero velocity at both
ends, tangent heading), so the reward -- the tracking reward against the spline -- is highest
when each waypoint is reached at its time. Extra observations: ``waypoint``, the next waypoint in
the body frame [m], and ``time_to_waypoint`` [s]; with ``disturbance_estimate=True`` the FT-DO
estimate ``disturbance``.
"""
from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from usv_mj import guidance
from usv_mj.suite import common, kernels, usv

_DEFAULT_TIME_LIMIT = 40.0  # s: the last waypoint is due at 32 s, then hold it
_CONTROL_TIMESTEP = 0.1     # s: 10 RK4 physics steps of 0.01 s
_N_WAYPOINTS = 5
_LEG_TIME = 8.0             # s between waypoints
_LEG_LENGTH = (1.5, 2.5)    # m
_LEG_TURN = np.pi / 3       # rad, largest change of leg direction

SUITE = containers.TaggedTasks()


@SUITE.add("benchmarking")
def course(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """Five random time-stamped waypoints."""
    physics = usv.Physics.for_fleet(1)
    task = Waypoints(estimator=common.ftdo(1, _CONTROL_TIMESTEP) if disturbance_estimate else None, random=random)
    return common.environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP,
                           environment_kwargs=environment_kwargs)


class Waypoints(common.VesselTask):
    """Reach ``_N_WAYPOINTS`` waypoints at their times with ``usv0``."""

    def __init__(self, *, estimator=None, random=None):
        super().__init__(["usv0"], control_timestep=_CONTROL_TIMESTEP, estimator=estimator, random=random)
        self.times, self.points = _LEG_TIME * np.arange(_N_WAYPOINTS + 1), np.zeros((_N_WAYPOINTS + 1, 2))

    def initialize_episode(self, physics):
        direction = self.random.uniform(-np.pi, np.pi)
        points = [np.zeros(2)]
        for _ in range(_N_WAYPOINTS):
            direction += self.random.uniform(-_LEG_TURN, _LEG_TURN)
            length = self.random.uniform(*_LEG_LENGTH)
            points.append(points[-1] + length * np.array([np.cos(direction), np.sin(direction)]))
        self.times, self.points = _LEG_TIME * np.arange(_N_WAYPOINTS + 1), np.array(points)
        self.references = [guidance.Waypoints(self.times, self.points, bc="clamped")]
        common.start_near_reference(physics, self, np.array([0.3, 0.3, 0.2]), np.zeros(3))
        super().initialize_episode(physics)

    def _observe_more(self, physics, obs):
        obs["waypoint"], obs["time_to_waypoint"] = waypoint, time_to = np.empty((1, 2)), np.empty((1, 1))
        kernels.waypoint_observe(physics.data.qpos, physics.agent_arrays(self.agents)[0], physics.time(), self.times,
                                 self.points, waypoint, time_to)

    def reward_and_observation(self, physics):
        """(:meth:`get_reward`, :meth:`get_observation`) of the same instant in one compiled call
        (:func:`usv_mj.suite.kernels.waypoint_step`) unless one of them is replaced."""
        cls = type(self)
        if (cls.get_reward is not common._GET_REWARD or cls.get_observation is not common._GET_OBSERVATION
                or cls._observe_more is not _OBSERVE_MORE or len(self._arrays(physics)[5]) > kernels.SUM_MAX):
            return self.get_reward(physics), self.get_observation(physics)
        qpos, qvel, ctrl, dof, qpos_index, ctrl_index, _, _ = self._arrays(physics)
        t = physics.time()
        rows, row, index = self._reference_rows(t, self._ahead)
        error, nu, heading, ref_vel, preview = self._outputs(len(dof), len(index))
        if self._reward_scratch is None:
            self._reward_scratch = tuple(np.empty(2 * len(self.agents)) for _ in range(3))
        x, exponent, gaussian = self._reward_scratch
        waypoint, time_to = np.empty((1, 2)), np.empty((1, 1))
        small_control = kernels.waypoint_step(qpos, qvel, dof, rows, row, index, error, nu, heading, ref_vel, preview,
                                              qpos_index, ctrl, ctrl_index, self._thrust_scale(physics),
                                              common.POSE_SCALE_ARG, x, exponent, t, self.times, self.points, waypoint,
                                              time_to)
        reward = float(kernels.reward_combine(x, np.exp(exponent, out=gaussian), small_control))
        obs = self._observation(physics, error, nu, heading, ref_vel, preview, more=False)
        obs["waypoint"], obs["time_to_waypoint"] = waypoint, time_to
        return reward, obs


_OBSERVE_MORE = Waypoints._observe_more  # as defined here
