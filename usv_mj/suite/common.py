"""The base Task of the USV domains: references, held environment inputs, observations, reward.

Every task drives ``agents`` (vessels, 3 normalized thrusts each) along one reference per agent.
Observations (an OrderedDict, leading axis over agents): ``error`` the tracking error
[R^T (p_d - p), psi_d - psi] in the body frame (m, m, rad); ``velocity`` nu (m/s, m/s, rad/s);
``heading`` [sin psi, cos psi]; ``reference_velocity`` R^T eta_d'; ``preview`` the reference 1, 2
and 3 s ahead in the body frame (3, 3); with an ``estimator``, ``disturbance`` its Delta_hat
(units of eta''). Domains add their own keys (``_observe_more``).

:class:`SuiteEnvironment` (what the domains build) steps by :meth:`VesselTask.reward_and_observation`:
reward and observation of the same instant in one compiled call (tests/test_suite_step.py checks
it against the two methods bit for bit); a class that replaces either method gets it called.
"""
from __future__ import annotations

import collections

import dm_env
import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from usv_mj import guidance, vessels
from usv_mj import hydrodynamics as hd
from usv_mj.environment import Environment
from usv_mj.reference_table import ReferenceTable
from usv_mj.registry import OBSERVERS
import usv_mj.suite.held as held  # the submodules, not the package (which imports the domains)
import usv_mj.suite.kernels as kernels

_PREVIEW = (1.0, 2.0, 3.0)  # s ahead of the reference preview points
_REWARD_RGBA = np.array([0.2, 0.8, 0.3, 1.0])  # hull colour at reward 1 (visualize_reward)
# FT-DO gains for a 10 Hz loop: linear error polynomial s^2 + 4 s + 4 = (s + 2)^2 (the default's
# (s + 20)^2 is unstable under forward Euler at dt = 0.1 s).
_POSE_SCALE = np.sqrt(-2 * np.log(0.1))  # rewards.tolerance's gaussian scale for value_at_margin 0.1
POSE_SCALE_ARG = float(_POSE_SCALE)  # the same double for the kernels: numba types a numpy scalar argument in ~1.4 us
FTDO_10HZ = {"kind": "ftdo", "alpha1": 1.0, "alpha2": 1.0, "alpha3": 4.0, "gamma1": 1.0, "gamma2": 1.0,
             "gamma3": 4.0}


def build_law(family, table: dict, *, dt: float, n: int):
    """A controller or observer (``family``: its registry) from a table, for ``n`` of the suite's hulls."""
    fleet = hd.FleetParams(tuple(vessels.get(vessels.DEFAULT).hull for _ in range(n)))
    return family.build(family.parse(table, family.name[:-1]), dt=dt, params=fleet, n=n)


def ftdo(n_agents: int, control_timestep: float):
    """The FT-DO (buildable, :data:`FTDO_10HZ` gains) for ``n_agents`` of the suite's hulls."""
    return build_law(OBSERVERS, FTDO_10HZ, dt=control_timestep, n=n_agents)


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def body_errors(eta, samples) -> np.ndarray:
    """[R^T (p_d - p), wrap(psi_d - psi)] for poses ``samples`` (..., 3) seen from ``eta``
    (..., 3) (broadcast)."""
    c, s = np.cos(eta[..., 2]), np.sin(eta[..., 2])
    d = samples - eta
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], wrap(d[..., 2])], -1)


class VesselTask(base.Task):
    """Track per-vessel references with normalized thrust; subclasses choose the references.

    ``agents``: the vessels the action drives (3 thrusters each); ``environment``: models with
    ``reset(rng)``, ``step(dt)`` and ``force(t, eta, nu)`` (wind, waves) or ``velocity(t, xy)``
    (current), sampled once per control step; ``estimator``: an observer (:func:`build_law`)
    whose Delta_hat is observed as ``disturbance``.
    """

    def __init__(self, agents, *, control_timestep, environment=(), estimator=None, random=None):
        super().__init__(random=random)
        self.agents = list(agents)
        self.control_timestep = control_timestep
        self.environment = list(environment)
        self.estimator = estimator
        self.references = []  # one guidance.Reference per agent, set by initialize_episode
        self._ahead = (0, *(round(p / control_timestep) for p in _PREVIEW))
        self._index = {(0,): np.zeros(1, np.int64), self._ahead: np.array(self._ahead, np.int64)}
        self._scale = None
        self._control_dt = None
        self._held = None  # the environment as the simulation holds it (built with the physics)
        self._fields = None  # its compiled twin's arguments (usv_mj.suite.held), packed per episode
        self._held_call = None  # (fields, physics, data, current alone, the kernel's arguments): held.bind
        self._reward_scratch = None  # get_reward's x, exponents, gaussians (never returned)
        self._bound = None  # (physics, its data, the arrays a step reads: see _arrays)
        self._shapes = None  # the base keys' shapes (_outputs)
        self._estimator_call = None  # (physics, its data, estimator, kernels.estimate's arguments or None)

    @property
    def references(self) -> list:
        return self._references

    @references.setter
    def references(self, references) -> None:
        self._references = list(references)
        pairs = [(r, np.array([i])) for i, r in enumerate(self._references)]
        self._table = ReferenceTable(pairs, len(self._references), self.control_timestep, block=512)

    def action_spec(self, physics):
        return specs.BoundedArray((3 * len(self.agents),), np.float64, -1.0, 1.0, name="thrust")

    def reference(self, t, ahead=(0,)) -> np.ndarray:
        """(n_agents, len(ahead), 3, 3): rows eta_d, eta_d', eta_d'' at t + ahead control steps.

        Read from samples on the control grid t_k = k dt, taken vectorized and extended on
        demand (a reference sample costs ~100 us; a step needs four); off the grid, sampled.
        """
        rows, row, index = self._reference_rows(t, ahead)
        return np.swapaxes(rows[row + index], 0, 1)

    def _reference_rows(self, t, ahead):
        """(rows (R, n_agents, 3, 3), row, index (len(ahead),)): rows[row + index] are
        :meth:`reference`'s in the table's layout (on the grid: the table's window itself, whose
        rows ``ReferenceTable.rows`` would return as a view)."""
        if not self._references:  # before the first episode (observation_spec): hold the origin
            self.references = [guidance.Line(speed=0.0) for _ in self.agents]
        k = t / self.control_timestep
        step = round(k)
        if abs(k - step) > 1e-6:
            return self._table.direct(t + np.asarray(ahead) * self.control_timestep), 0, np.arange(len(ahead))
        index = self._index.get(ahead) if isinstance(ahead, tuple) else None
        table, count = self._table, ahead[-1] + 1
        if step < table.k0 or step + count > table.k0 + len(table.table):  # ReferenceTable.rows's refill
            table.fill(step, max(table.block, count))
        return table.table, step - table.k0, np.asarray(ahead, np.int64) if index is None else index

    def _arrays(self, physics):
        """(qpos, qvel, ctrl, dof, qpos index, ctrl index, ctrl lower, upper bound) of the agents
        on ``physics`` (dm_control's MjData keeps one array object per field), bound once per
        physics and data."""
        bound = self._bound
        if bound is None or bound[0] is not physics or bound[1] is not physics.data:
            data = physics.data
            self._bound = bound = (physics, data, (data.qpos, data.qvel, data.ctrl, physics.fleet_dof(self.agents),
                                                   *physics.agent_arrays(self.agents)))
        return bound[2]

    def initialize_episode(self, physics):
        rng = np.random.default_rng(self.random.randint(2 ** 31))
        for model in self.environment:
            model.reset(rng)
        self._fields = held.held_fields(self.environment, len(physics.vessels)) if self.environment else None
        self._control_dt = None
        self._hold_environment(physics, 0.0)
        if self.estimator is not None:
            self.estimator.reset(0.0, *physics.fleet_state(self.agents))
        if self.visualize_reward:
            self._show_reward(physics)

    def before_step(self, action, physics):
        _, _, ctrl, _, _, ctrl_index, lo, hi = self._arrays(physics)  # physics.set_normalized_thrusts
        kernels.set_thrust(np.asarray(action, dtype=float).reshape(len(ctrl_index)), ctrl, ctrl_index, lo, hi)
        if self.environment:
            self._hold_environment(physics, self._control_dt or 0.0)
        if self.estimator is not None:  # the force the observer is told was applied over the step
            self._applied_tau = physics.applied_taus(self.agents)
        self._t_before = physics.time()

    def after_step(self, physics):
        self._control_dt = physics.time() - self._t_before
        if self.estimator is not None:
            self._estimate(physics)
        if self.visualize_reward:
            self._show_reward(physics)

    def _estimate(self, physics):
        """``estimator.update`` at the step's end, in one compiled call for the FT-DO
        (:func:`usv_mj.suite.kernels.estimate` on its ``kernel_spec`` state)."""
        estimator, bound = self.estimator, self._estimator_call
        if bound is None or bound[0] is not physics or bound[1] is not physics.data or bound[2] is not estimator:
            spec = getattr(estimator, "kernel_spec", None)
            spec = spec() if spec is not None else None
            args = None
            if spec is not None and spec[0] is kernels.ftdo_kernel:
                data, n = physics.data, len(self.agents)
                args = (data.qpos, data.qvel, physics.fleet_dof(self.agents), np.empty((n, 3)), np.empty((n, 3)),
                        float(estimator.dt), *spec[1])
            self._estimator_call = bound = (physics, physics.data, estimator, args)
        if bound[3] is None or estimator._convert or self._applied_tau.shape != bound[3][3].shape:
            eta, nu = physics.fleet_state(self.agents)
            estimator.update(physics.time(), eta, nu, self._applied_tau)
            return
        args = bound[3]
        kernels.estimate(*args[:5], self._applied_tau, *args[5:])

    def _show_reward(self, physics):
        """Blend each agent's ``<vessel>_hull`` material from its default towards green (reward^4)."""
        colors = physics.named.model.mat_rgba
        names = [f"{v}_hull" for v in self.agents]
        if getattr(self, "_hull_rgba", None) is None:
            self._hull_rgba = colors[names].copy()
        blend = np.clip(self.get_reward(physics), 0.0, 1.0) ** 4
        colors[names] = (1.0 - blend) * self._hull_rgba + blend * _REWARD_RGBA

    def _hold_environment(self, physics, dt):
        """Wind/wave forces and current at the start of a control step, held over it: the
        simulation's own :meth:`usv_mj.environment.Environment.update`, compiled
        (:mod:`usv_mj.suite.held`) when the models allow."""
        if not self.environment:
            return
        if self._fields is not None:
            call = self._held_call
            if call is None or call[0] is not self._fields or call[1] is not physics or call[2] is not physics.data:
                data, coupling = physics.data, physics.coupling
                call = self._held_call = (self._fields, physics, data, *held.bind(
                    data.qpos, data.qvel, physics.fleet_dof(physics.vessels), coupling.current,
                    coupling.external_force, self._fields))
            (held.update_current if call[3] else held.update)(physics.time(), *call[4])
            return
        eta, nu = physics.fleet_state(physics.vessels)
        if self._held is None:
            every = np.arange(len(eta))
            self._held = Environment(harmonic=[], currents=[(m, every) for m in self.environment if m.effect == "current"],
                                     forces=[(m, every) for m in self.environment if m.effect == "force"])
        self._held.update(physics.time(), dt, eta, nu, physics.coupling)

    def get_observation(self, physics):
        qpos, qvel, _, dof, _, _, _, _ = self._arrays(physics)
        rows, row, index = self._reference_rows(physics.time(), self._ahead)
        error, nu, heading, ref_vel, preview = self._outputs(len(dof), len(index))
        kernels.observe(qpos, qvel, dof, rows, row, index, error, nu, heading, ref_vel, preview)
        return self._observation(physics, error, nu, heading, ref_vel, preview)

    def _outputs(self, n, ahead):
        """Fresh arrays for the base keys of ``n`` agents, ``ahead`` reference rows (the previews and now)."""
        shapes = self._shapes
        if shapes is None or shapes[0] != (n, ahead):
            self._shapes = shapes = ((n, ahead), (n, 3), (n, 2), (n, ahead - 1, 3))
        empty, three = np.empty, shapes[1]
        return empty(three), empty(three), empty(shapes[2]), empty(three), empty(shapes[3])

    def _observation(self, physics, error, nu, heading, ref_vel, preview, more=True):
        obs = collections.OrderedDict()  # then set: ~0.4 us against ~1 us from keywords
        obs["error"], obs["velocity"], obs["heading"] = error, nu, heading
        obs["reference_velocity"], obs["preview"] = ref_vel, preview
        if self.estimator is not None:
            obs["disturbance"] = self.estimator.delta_hat.copy()
        if more:
            self._observe_more(physics, obs)
        return obs

    def _observe_more(self, physics, obs) -> None:
        """A domain's own observation keys, added to the base ``obs`` in place."""

    def reward_and_observation(self, physics):
        """(:meth:`get_reward`, :meth:`get_observation`) of the same instant, the base task's
        reward and observation in one compiled call (:class:`SuiteEnvironment` steps by it)."""
        cls = type(self)
        qpos, qvel, ctrl, dof, qpos_index, ctrl_index, _, _ = self._arrays(physics)
        if (cls.get_reward is not _GET_REWARD or cls.get_observation is not _GET_OBSERVATION
                or len(ctrl_index) > kernels.SUM_MAX):
            return self.get_reward(physics), self.get_observation(physics)
        rows, row, index = self._reference_rows(physics.time(), self._ahead)
        error, nu, heading, ref_vel, preview = self._outputs(len(dof), len(index))
        if self._reward_scratch is None:
            self._reward_scratch = tuple(np.empty(2 * len(self.agents)) for _ in range(3))
        x, exponent, gaussian = self._reward_scratch
        small_control = kernels.observe_reward(qpos, qvel, dof, rows, row, index, error, nu, heading, ref_vel, preview,
                                               qpos_index, ctrl, ctrl_index, self._thrust_scale(physics), POSE_SCALE_ARG,
                                               x, exponent)
        reward = float(kernels.reward_combine(x, np.exp(exponent, out=gaussian), small_control))
        return reward, self._observation(physics, error, nu, heading, ref_vel, preview)

    def _pose_errors(self, physics):
        """(distance (n,), |wrap(psi_d - psi)| (n,), thrust over its largest magnitude (3n,)) now."""
        qpos_index, ctrl_index, _, _ = physics.agent_arrays(self.agents)
        rows, row, index = self._reference_rows(physics.time(), (0,))
        d = physics.data.qpos[qpos_index].reshape(-1, 3) - rows[row + index[0], :, 0]
        distance = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        return distance, np.abs(wrap(d[:, 2])), physics.data.ctrl[ctrl_index] / self._thrust_scale(physics)

    def get_reward(self, physics):
        qpos, _, ctrl, _, qpos_index, ctrl_index, _, _ = self._arrays(physics)
        if len(ctrl_index) > kernels.SUM_MAX:  # numpy sums this many thrusters pairwise
            return float(np.mean(tracking_reward(*self._pose_errors(physics))))
        rows, row, index = self._reference_rows(physics.time(), (0,))
        if self._reward_scratch is None:
            self._reward_scratch = tuple(np.empty(2 * len(self.agents)) for _ in range(3))
        x, exponent, gaussian = self._reward_scratch
        small_control = kernels.reward_terms(qpos, qpos_index, rows, row + index[0], ctrl, ctrl_index,
                                             self._thrust_scale(physics), POSE_SCALE_ARG, x, exponent)
        return float(kernels.reward_combine(x, np.exp(exponent, out=gaussian), small_control))

    def agent_rewards(self, physics) -> np.ndarray:
        """(n_agents,): each agent's :func:`tracking_reward` with its own thrusters' small_control
        (the multi-agent reward; :meth:`get_reward` averages over all thrusters)."""
        distance, heading, action = self._pose_errors(physics)
        return np.concatenate([tracking_reward(distance[i:i + 1], heading[i:i + 1], a)
                               for i, a in enumerate(action.reshape(len(self.agents), -1))])

    def _thrust_scale(self, physics):
        if self._scale is None:
            self._scale = np.concatenate([np.abs(physics.ctrl_range(v)).max(1) for v in self.agents])
        return self._scale


_GET_REWARD, _GET_OBSERVATION = VesselTask.get_reward, VesselTask.get_observation  # as defined here


class SuiteEnvironment(control.Environment):
    """dm_control's Environment whose step takes reward and observation from the task's
    ``reward_and_observation`` (one compiled call for a :class:`VesselTask`); the same TimeSteps.

    A step is :meth:`begin_step`, ``physics.step(n_sub_steps)``, :meth:`end_step`, so that a
    batch (:mod:`usv_mj.suite.vector`) can step the physics of many environments in one call.
    """

    def begin_step(self, action):
        """The step up to the physics: None if :meth:`end_step` is to follow the physics; the
        TimeStep if the step was taken whole (the reset after a last step, or a task without
        ``reward_and_observation``: dm_control's own step)."""
        if self._reset_next_step or getattr(self._task, "reward_and_observation", None) is None:
            return super().step(action)
        self._task.before_step(action, self._physics)
        return None

    def end_step(self):
        """The step after ``physics.step(n_sub_steps)``: the task's after_step, reward and observation."""
        task, physics = self._task, self._physics
        task.after_step(physics)
        reward, observation = task.reward_and_observation(physics)
        if self._flat_observation:
            observation = control.flatten_observation(observation)
        self._step_count += 1
        discount = 1.0 if self._step_count >= self._step_limit else task.get_termination(physics)
        if discount is not None:
            self._reset_next_step = True
            return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, observation)
        return dm_env.TimeStep(dm_env.StepType.MID, reward, 1.0, observation)

    def step(self, action):
        time_step = self.begin_step(action)
        if time_step is not None:
            return time_step
        self._physics.step(self._n_sub_steps)
        return self.end_step()


def tracking_reward(distance, heading_error, action):
    """position * (3 + heading) / 4 * (4 + small_control) / 5, as ``rewards.tolerance`` gives them.

    position (distance [m]): 1 within 0.1 m, 0.1 at 1.1 m (gaussian); heading (|error| [rad]):
    1 within 0.05 rad, 0.1 at 0.55 rad (the same call on 2 |error|); small_control: mean over
    thrusters of 1 - a^2 (quadratic), a the thrust over its largest magnitude. Shapes (n,), (n,),
    (k,) -> (n,). ``rewards.tolerance``'s operations without its argument checks (which cost
    ~20 us a call): the same bits (tests/test_suite_fast.py compares them).
    """
    n = len(distance)
    x = np.concatenate([distance, 2.0 * heading_error])  # tolerance(bounds=(0, 0.1), margin=1, gaussian)
    gaussian = np.exp(-0.5 * (np.where(x < 0.0, 0.0 - x, x - 0.1) * _POSE_SCALE) ** 2)
    pose = np.where((0.0 <= x) & (x <= 0.1), 1.0, gaussian)
    # tolerance(bounds=(0, 0), margin=1, value_at_margin=0, quadratic): |a| < 1 -> 1 - a^2, else 0
    small_control = np.where(np.abs(action) < 1.0, 1.0 - action * action, 0.0).mean()
    return pose[:n] * (3.0 + pose[n:]) / 4.0 * (4.0 + small_control) / 5.0


def gaussian_tolerance(x: float, upper: float, margin: float) -> float:
    """``rewards.tolerance(x, bounds=(0, upper), margin=margin, value_at_margin=0.1)`` of a number
    (gaussian), its operations without the argument checks."""
    if 0.0 <= x <= upper:
        return 1.0
    q = (0.0 - x if x < 0.0 else x - upper) / margin * _POSE_SCALE  # a numpy float64
    return float(np.exp(-0.5 * q ** 2))  # numpy's scalar power (pow), as tolerance's: not q * q


def environment(physics, task, *, time_limit, control_timestep, environment_kwargs=None):
    return SuiteEnvironment(physics, task, time_limit=time_limit, control_timestep=control_timestep,
                            **(environment_kwargs or {}))


def start_near_reference(physics, task, pose_noise, speed_noise):
    """Put each agent at its eta_d(0) plus noise, moving at eta_d'(0) (body frame) plus noise."""
    for vessel, ref in zip(task.agents, task.reference(0.0)[:, 0]):
        eta = ref[0] + task.random.uniform(-1.0, 1.0, 3) * pose_noise
        c, s = np.cos(eta[2]), np.sin(eta[2])
        nu = np.array([c * ref[1, 0] + s * ref[1, 1], -s * ref[1, 0] + c * ref[1, 1], ref[1, 2]])
        physics.set_pose(vessel, eta, nu + task.random.uniform(-1.0, 1.0, 3) * speed_noise)
