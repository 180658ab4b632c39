"""Path following: one CyberShip II follows a waypoint path (straight legs) at a desired speed in a
current, judged by the cross-track error, not by the time it reaches each point.

``los_course``: four legs of 6 m from the origin, each turning by up to +-45 deg from the last
(random through ``self.random``), desired speed U_d = 0.3 m/s, a constant current of 0.03-0.05
m/s in a random direction. The time-parameterised reference of the base task (observed as
``error``, ``preview``) is the path travelled at U_d. Extra observation ``path``: [y_e, wrap(pi_p -
psi), distance left] (m, rad, m) against the nearest leg. Reward: tolerance(|y_e|; 1 within 0.1 m,
0.1 at 1.1 m) x (3 + tolerance(|u - U_d|; 1 within 0.05 m/s, 0.1 at 0.35 m/s)) / 4.
``harbour``: a fixed route of three legs (0, 0) -> (8, 0) -> (12, 4) -> (12, 12) through a 3.4 m
channel between two piers, past a buoy outside the turn and through a 3 m gate of two buoys; a
random 0.02-0.04 m/s current. Extra observation ``obstacles``: the nearest obstacle's centre in
the body frame [m]. The reward is 0 while the hull touches an obstacle.
The baseline ``los_autopilot`` (:mod:`usv_mj.suite.baselines`) is integral LOS + the heading
autopilot and surge PI, commanding no sway force.
"""
from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from usv_mj import guidance, los, scene, vessels
from usv_mj.environment import current
from usv_mj.environment.hulls import HullGeometry
from usv_mj.registry import DISTURBANCES
from usv_mj.suite import common, kernels, usv

_DEFAULT_TIME_LIMIT = 60.0  # s: 18 m of the 24 m course at U_d
_CONTROL_TIMESTEP = 0.1     # s
_LEGS, _LEG_LENGTH, _LEG_TURN = 4, 6.0, np.pi / 4
SPEED = 0.3                 # m/s, U_d
_CURRENT_SPEED = (0.03, 0.05)  # m/s

_HARBOUR_ROUTE = ((0.0, 0.0), (8.0, 0.0), (12.0, 4.0), (12.0, 12.0))
_HARBOUR = (scene.Obstacle(name="pier_north", kind="box", pos=(4.0, 2.2), size=(3.0, 0.5)),
            scene.Obstacle(name="pier_south", kind="box", pos=(4.0, -2.2), size=(3.0, 0.5)),
            scene.Obstacle(name="buoy_turn", kind="cylinder", pos=(10.0, -1.0), radius=0.3),
            scene.Obstacle(name="gate_west", kind="cylinder", pos=(10.5, 8.0), radius=0.3),
            scene.Obstacle(name="gate_east", kind="cylinder", pos=(13.5, 8.0), radius=0.3))
_HARBOUR_CURRENT = (0.02, 0.04)  # m/s

SUITE = containers.TaggedTasks()


@SUITE.add("benchmarking")
def los_course(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """Four random straight legs in a current; reward on the cross-track error and speed."""
    physics = usv.Physics.for_fleet(1)
    task = PathFollowing(estimator=common.ftdo(1, _CONTROL_TIMESTEP) if disturbance_estimate else None,
                         random=random)
    return common.environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP,
                              environment_kwargs=environment_kwargs)


@SUITE.add("benchmarking")
def harbour(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, disturbance_estimate=False):
    """A fixed route between piers and buoys in a current; no reward while touching an obstacle."""
    physics = usv.Physics.for_fleet(1, obstacles=_HARBOUR)
    task = PathFollowing(route=_HARBOUR_ROUTE, obstacles=_HARBOUR, current_speed=_HARBOUR_CURRENT,
                         estimator=common.ftdo(1, _CONTROL_TIMESTEP) if disturbance_estimate else None, random=random)
    return common.environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP,
                              environment_kwargs=environment_kwargs)


def nearest_leg(path: los.Path, xy) -> tuple[int, float, float]:
    """(leg, x_e, y_e) of the leg nearest ``xy`` (projection clipped to each leg)."""
    errors = [los.path_errors(path, k, xy) for k in range(len(path.length))]
    clipped = [np.hypot(min(max(x, 0.0), path.length[k]) - x, y) for k, (x, y) in enumerate(errors)]
    k = int(np.argmin(clipped))
    return k, *errors[k]


class PathFollowing(common.VesselTask):
    """Follow ``self.path`` with ``usv0`` at :data:`SPEED`: a random course, or a fixed ``route``
    among ``obstacles``."""

    def __init__(self, *, route=None, obstacles=(), current_speed=_CURRENT_SPEED, estimator=None, random=None):
        self.route, self.obstacles, self.current_speed = route, tuple(obstacles), current_speed
        hull = vessels.get(vessels.DEFAULT)
        self._current = DISTURBANCES.build(DISTURBANCES.parse({"kind": "current"}, "current"), n=1,
                                           rng=np.random.default_rng(0),
                                           hulls=[HullGeometry(wind=hull.wind, waves=hull.waves)])
        super().__init__(["usv0"], control_timestep=_CONTROL_TIMESTEP, environment=[self._current],
                         estimator=estimator, random=random)
        self.path = los.polyline([[0.0, 0.0], [_LEG_LENGTH, 0.0]])
        self._centres = np.array([o.pos for o in self.obstacles], dtype=float).reshape(-1, 2)

    def _course(self):
        if self.route is not None:
            return self.route
        direction, points = 0.0, [np.zeros(2)]
        for _ in range(_LEGS):
            points.append(points[-1] + _LEG_LENGTH * np.array([np.cos(direction), np.sin(direction)]))
            direction += self.random.uniform(-_LEG_TURN, _LEG_TURN)
        return points

    def initialize_episode(self, physics):
        self.path = los.polyline(self._course())
        self.references = [guidance.Waypoints(self.path.start / SPEED, self.path.points, bc="natural")]
        self._current.params = current.CurrentParams(speed=self.random.uniform(*self.current_speed),
                                                     direction=self.random.uniform(-np.pi, np.pi))
        physics.set_disturbance([None])
        common.start_near_reference(physics, self, np.array([0.3, 0.3, 0.2]), np.zeros(3))
        super().initialize_episode(physics)

    def _observe_more(self, physics, obs):
        path, j = self.path, int(physics.fleet_dof(self.agents)[0])
        obs["path"] = row = np.empty((1, 3))
        nearest = np.empty((1, 2))
        kernels.path_observe(physics.data.qpos, j, path.points, path.angle, path.length, path.start, self._centres,
                             row, nearest)
        if self.obstacles:  # the nearest centre, body_errors(eta, centre)[:2]
            obs["obstacles"] = nearest

    def _nearest_leg(self, eta):
        """:func:`nearest_leg` of ``eta``'s position on ``self.path``, compiled."""
        path = self.path
        # the position as Python floats (the same doubles): numba types a numpy scalar argument in ~1.4 us
        return kernels.nearest_leg(path.points, path.angle, path.length, float(eta[0]), float(eta[1]))

    def get_reward(self, physics):
        path, data = self.path, physics.data
        return self._reward(physics, *kernels.path_reward_terms(
            data.qpos, data.qvel, int(physics.fleet_dof(self.agents)[0]), path.points, path.angle, path.length, SPEED,
            common.POSE_SCALE_ARG, 2.0))

    def _reward(self, physics, track_in, track, speed_in, speed):
        """The reward from :func:`usv_mj.suite.kernels.path_reward_terms`: the tolerances' np.exp."""
        track = 1.0 if track_in else float(np.exp(track))  # common.gaussian_tolerance's np.exp of a number
        speed = 1.0 if speed_in else float(np.exp(speed))
        touching = self.obstacles and physics.data.ncon > 0   # the hull's only contacts are obstacles
        return 0.0 if touching else float(track * (3.0 + speed) / 4.0)

    def reward_and_observation(self, physics):
        """(:meth:`get_reward`, :meth:`get_observation`) of the same instant in one compiled call
        (:func:`usv_mj.suite.kernels.path_step`) unless one of them is replaced."""
        cls = type(self)
        if (cls.get_reward is not _GET_REWARD or cls.get_observation is not common._GET_OBSERVATION
                or cls._observe_more is not _OBSERVE_MORE):
            return self.get_reward(physics), self.get_observation(physics)
        qpos, qvel, _, dof, _, _, _, _ = self._arrays(physics)
        rows, row, index = self._reference_rows(physics.time(), self._ahead)
        error, nu, heading, ref_vel, preview = self._outputs(len(dof), len(index))
        path, path_row, nearest = self.path, np.empty((1, 3)), np.empty((1, 2))
        terms = kernels.path_step(qpos, qvel, dof, rows, row, index, error, nu, heading, ref_vel, preview, path.points,
                                  path.angle, path.length, path.start, self._centres, path_row, nearest, SPEED,
                                  common.POSE_SCALE_ARG, 2.0)
        obs = self._observation(physics, error, nu, heading, ref_vel, preview, more=False)
        obs["path"] = path_row
        if self.obstacles:
            obs["obstacles"] = nearest
        return self._reward(physics, *terms), obs


_GET_REWARD, _OBSERVE_MORE = PathFollowing.get_reward, PathFollowing._observe_more  # as defined here
