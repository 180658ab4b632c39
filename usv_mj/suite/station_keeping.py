"""Station keeping: hold a pose against current and disturbances.

``calm``: a constant current of 0.03-0.06 m/s in a random direction and the analytic sinusoidal
disturbance d(t) of :func:`usv_mj.environment.analytic.sinusoids` (amplitudes 0.01 m/s^2 in x, y
and 0.005 rad/s^2 in yaw, periods 10-30 s, random phases; evaluated exactly at every RK4 stage).
``rough``: the same current, plus wind (2 m/s Harris gusts) and an irregular sea (JONSWAP
H_s = 3 cm, T_p = 1.0 s, cos-2s spreading, 15 x 2 components; 1:70 model scale of H_s = 2.1 m,
T_p = 8.4 s) from
:mod:`usv_mj.environment.wind` and ``waves``, both from random directions, their forces held over
each 0.1 s control step. If those modules cannot be imported, ``rough`` falls back to the
analytic sinusoids at four times the calm amplitude. ``rough`` also observes the FT-DO estimate
of the lumped disturbance (``disturbance``; task option ``disturbance_estimate``, default True
for ``rough``, False for ``calm``).

The vessel starts within 1 m and 0.5 rad of the target pose, drifting at up to 0.05 m/s.
"""
from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from usv_mj import guidance
from usv_mj import vessels
from usv_mj.environment import analytic, current
from usv_mj.environment.hulls import HullGeometry
from usv_mj.registry import DISTURBANCES
from usv_mj.suite import common, usv

_DEFAULT_TIME_LIMIT = 30.0  # s
_CONTROL_TIMESTEP = 0.1     # s: 10 RK4 physics steps of 0.01 s
_CURRENT_SPEED = (0.03, 0.06)  # m/s
_SINUSOID = np.array([0.01, 0.01, 0.005])  # m/s^2, m/s^2, rad/s^2

SUITE = containers.TaggedTasks()

_WIND = {"kind": "wind", "speed": 2.0, "gusts": "harris", "n_harmonics": 50}
_WAVES = {"kind": "waves", "hs": 0.03, "tp": 1.0, "n_frequencies": 15, "n_directions": 2}


def _field(table, rng):
    """A current, wind or wave model on the suite's hull, built by the registry."""
    hull = vessels.get(vessels.DEFAULT)
    return DISTURBANCES.build(DISTURBANCES.parse(table, table["kind"]), n=1, rng=rng,
                              hulls=[HullGeometry(wind=hull.wind, waves=hull.waves)])


def _sea(rng):
    return [_field(_WIND, rng), _field(_WAVES, rng)]


def _make(rough, time_limit, random, environment_kwargs, disturbance_estimate):
    physics = usv.Physics.for_fleet(1)
    estimator = common.ftdo(1, _CONTROL_TIMESTEP) if disturbance_estimate else None
    task = StationKeeping(rough=rough, estimator=estimator, random=random)
    return common.environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP,
                           environment_kwargs=environment_kwargs)


@SUITE.add("benchmarking")
def calm(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """Current and small analytic sinusoids."""
    return _make(False, time_limit, random, environment_kwargs, disturbance_estimate)


@SUITE.add("benchmarking")
def rough(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=True):
    """Current, wind and waves (or 4x sinusoids without them); observes the FT-DO estimate."""
    return _make(True, time_limit, random, environment_kwargs, disturbance_estimate)


class StationKeeping(common.VesselTask):
    """Hold ``usv0`` at the origin with a random target heading."""

    def __init__(self, *, rough=False, estimator=None, random=None):
        rng = np.random.default_rng(0)  # replaced per episode in initialize_episode
        self._current = _field({"kind": "current"}, rng)
        sea = _sea(rng) if rough else []
        super().__init__(["usv0"], control_timestep=_CONTROL_TIMESTEP, environment=[self._current, *sea], estimator=estimator, random=random)
        self._sea = sea
        self._sinusoid_scale = 4.0 if rough and not sea else (0.0 if rough else 1.0)

    def initialize_episode(self, physics):
        self.references = [guidance.Line(heading=self.random.uniform(-np.pi, np.pi), speed=0.0)]
        self._current.params = current.CurrentParams(speed=self.random.uniform(*_CURRENT_SPEED),
                                                     direction=self.random.uniform(-np.pi, np.pi))
        for model in self._sea:
            model.direction = self.random.uniform(-np.pi, np.pi)  # towards [rad]; waves redraw on reset
        if self._sinusoid_scale:
            physics.set_disturbance([analytic.sinusoids(
                self._sinusoid_scale * _SINUSOID, 2 * np.pi / self.random.uniform(10.0, 30.0, 3),
                self.random.uniform(-np.pi, np.pi, 3))])
        else:
            physics.set_disturbance([None])
        common.start_near_reference(physics, self, np.array([1.0, 1.0, 0.5]), np.array([0.05, 0.05, 0.02]))
        super().initialize_episode(physics)
