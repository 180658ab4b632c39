"""Trajectory tracking: one CyberShip II on thrusters follows a time-parameterised reference.

Tasks: ``td1`` and ``td2`` (the paper's T_D1, T_D2, Li et al. 2023, sec. 4), ``circle`` and
``lemniscate`` (general references with a random phase / centre). The episode starts near
eta_d(0) moving at the reference's velocity (pose noise +-0.5 m, +-0.3 rad; speed noise
+-0.05 m/s, +-0.05 rad/s).

The paper tracks T_D1, T_D2 with an unbounded generalized force. T_D1's heading ramp
psi_d = 0.2 t + 2 demands sway at up to ~0.9 m/s, T_D2's ~0.3 m/s, but CyberShip II's bow tunnel
thruster gives at most 0.171 N of sway force (a steady 0.058 m/s against the sway damping), so
sway is nearly unactuated: the best return is well below the number of steps (the reward weighs
position 3:1 over heading), and turning paths are followed with a sideslip.
Task option ``disturbance_estimate=True`` adds the FT-DO estimate as ``disturbance``.
"""
from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from usv_mj import guidance
from usv_mj.suite import common, usv

_DEFAULT_TIME_LIMIT = 40.0  # s: one period of T_D1 and of T_D2's sinusoid (0.05 pi rad/s)
_CONTROL_TIMESTEP = 0.1     # s: 10 RK4 physics steps of 0.01 s

SUITE = containers.TaggedTasks()


def _paper_td1(random):
    return guidance.PaperTD1()


def _paper_td2(random):
    return guidance.PaperTD2()


def _circle(random):
    return guidance.Circle(radius=3.0, speed=0.3, phase=random.uniform(-np.pi, np.pi))


def _lemniscate(random):
    return guidance.Lemniscate(size=4.0, period=80.0, center=random.uniform(-1.0, 1.0, 2))


def _make(reference, time_limit, random, environment_kwargs, disturbance_estimate):
    physics = usv.Physics.for_fleet(1)
    estimator = common.ftdo(1, _CONTROL_TIMESTEP) if disturbance_estimate else None
    task = Track(reference, estimator=estimator, random=random)
    return common.environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP,
                           environment_kwargs=environment_kwargs)


@SUITE.add("benchmarking")
def td1(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """The paper's T_D1 = [6 sin(0.05 pi t), 2 cos(0.05 pi t), 0.2 t + 2]."""
    return _make(_paper_td1, time_limit, random, environment_kwargs, disturbance_estimate)


@SUITE.add("benchmarking")
def td2(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """The paper's T_D2 = [sin(0.05 pi t) + 0.15 t, 0.2 t, 0.2 t]."""
    return _make(_paper_td2, time_limit, random, environment_kwargs, disturbance_estimate)


@SUITE.add("benchmarking")
def circle(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """A 3 m circle at 0.3 m/s from a random polar angle, tangent heading."""
    return _make(_circle, time_limit, random, environment_kwargs, disturbance_estimate)


@SUITE.add("benchmarking")
def lemniscate(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """A 4 m lemniscate of Gerono, period 80 s, centre within +-1 m, tangent heading."""
    return _make(_lemniscate, time_limit, random, environment_kwargs, disturbance_estimate)


class Track(common.VesselTask):
    """Follow ``make_reference(random)`` with ``usv0``."""

    def __init__(self, make_reference, *, pose_noise=(0.5, 0.5, 0.3), speed_noise=(0.05, 0.05, 0.05),
                 random=None, **kwargs):
        super().__init__(["usv0"], control_timestep=_CONTROL_TIMESTEP, random=random, **kwargs)
        self._make_reference = make_reference
        self._pose_noise, self._speed_noise = np.asarray(pose_noise), np.asarray(speed_noise)

    def initialize_episode(self, physics):
        self.references = [self._make_reference(self.random)]
        common.start_near_reference(physics, self, self._pose_noise, self._speed_noise)
        super().initialize_episode(physics)
