"""The plant of a run: the compiled scene of the fleet, its couplings, and the one place that reads
the fleet's state and actuation for both vessel dynamics.

Planar vessels (``planar_3dof``: joints x, y, yaw) are coupled by :class:`usv_mj.coupling.HydroCoupling`,
6-DOF vessels (``otter_6dof``: a free joint) by :class:`usv_mj.coupling6.Coupling6`; neither touches
the other's vessels. The loop sees every vessel in the planar frame of MuJoCo's world (x, y, yaw about
z up): eta = [x, y, yaw], nu = [u, v, r] (body FLU). For a 6-DOF vessel that view is eta6[[0, 1, 5]],
nu6[[0, 1, 5]] of its full state (:func:`usv_mj.coupling6.world_states`, world z up / body FLU);
:meth:`Plant.state6` gives the full state. A fleet of planar vessels only takes exactly the code
path (and numbers) it took before 6-DOF vessels existed.

Actuation of a 6-DOF vessel: its propellers' ctrl are shaft-speed commands; the applied tau is the
thrust wrench of the shaft speeds (MJCF filter states), [T1 + T2, 0, N] in the planar FLU frame
(:class:`usv_mj.actuation.PropellerAllocation`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj.actuation import PropellerAllocation
from usv_mj.coupling import HydroCoupling
from usv_mj.fastloop import applied_tau as _applied_tau, read_state as _read_state
from usv_mj.fastloop_kernels import lumped_disturbance as _lumped_disturbance  # the one kernel of Delta
from usv_mj.scene import Obstacle, SceneVessel, actuator_names, build_scene, vessel_actuators

__all__ = ["Plant", "build_plant", "PROPELLERS"]

PROPELLERS = ("thruster_port", "thruster_stbd")  # MJCF actuators of a 6-DOF (otter_6dof) vessel


@dataclass
class Plant:
    """The compiled scene of the fleet, its data and couplings, and fleet-wide index arrays.

    ``coupling`` couples the planar vessels (None if there are none), ``coupling6`` the 6-DOF ones.
    ``actuator_ids`` (n, ka) and ``bmat`` (n, 3, ka) are fleet-wide (a 6-DOF row: its propellers, then
    -1; its B row is zero: its tau comes from the shaft speeds). ``vessel_actuators[i]``: vessel i's ids.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    coupling: HydroCoupling | None
    names: list[str]
    hulls: list
    actuators: list[list[str]]  # MJCF motor names per vessel, in model order
    coupling6: object = None
    planar: np.ndarray = None
    six: np.ndarray = None
    actuator_ids: np.ndarray = None
    bmat: np.ndarray = None
    vessel_actuators: list = None
    mass_inv: np.ndarray = None
    propellers: list = None     # per 6-DOF vessel (in ``six`` order): PropellerAllocation
    strips: list = None         # per 6-DOF vessel (in ``six`` order): its wave strips (StripHull) or None
    fleet_fields: object = None # fleet-wide current and force of Environment.update (mixed fleets)
    seas6: list = None          # (Waves6, coupling6 rows) of each sea on 6-DOF vessels (first period)
    wind6: bool = False         # a wind acts on 6-DOF vessels (first period)
    wind_heights: np.ndarray = None  # per 6-DOF vessel: [H_F, H_L] of its [wind] [m] (the loads' lever arms)

    @property
    def n(self) -> int:
        return len(self.names)

    @property
    def planar_only(self) -> bool:
        return self.six.size == 0

    # --- state ---------------------------------------------------------------------------------
    def state(self, eta: np.ndarray, nu: np.ndarray) -> None:
        """The planar view (n, 3) of every vessel into ``eta``, ``nu`` (in place)."""
        d = self.data
        if self.planar_only:
            _read_state(d.qpos, d.qvel, self.coupling.dof, eta, nu)
            return
        if self.planar.size:
            e, v = np.empty((self.planar.size, 3)), np.empty((self.planar.size, 3))
            _read_state(d.qpos, d.qvel, self.coupling.dof, e, v)
            eta[self.planar], nu[self.planar] = e, v
        e6, v6 = self._state6()
        eta[self.six], nu[self.six] = e6[:, (0, 1, 5)], v6[:, (0, 1, 5)]

    def _state6(self):
        c = self.coupling6
        e6, v6 = np.empty((self.six.size, 6)), np.empty((self.six.size, 6))
        from usv_mj.coupling6 import world_states  # noqa: PLC0415
        world_states(self.data.qpos, self.data.qvel, c.qadr, c.dadr, e6, v6)
        return e6, v6

    def state6(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(eta6, nu6), each (n, 6), world z up / body FLU (NaN rows: planar vessels); None without
        6-DOF vessels."""
        if self.planar_only:
            return None
        eta6, nu6 = np.full((self.n, 6), np.nan), np.full((self.n, 6), np.nan)
        eta6[self.six], nu6[self.six] = self._state6()
        return eta6, nu6

    def reset(self, vessels) -> None:
        """qpos, qvel from each vessel's eta0, nu0 (3-vectors; a 6-DOF hull starts at z = 0, level:
        it settles to its hydrostatic rest in ~1 s). Call after ``mj_resetData``."""
        d = self.data
        for k, i in enumerate(self.planar):
            eta0, nu0 = np.array(vessels[i].eta0), np.array(vessels[i].nu0)
            j = self.coupling.dof[k] + np.arange(3)
            d.qpos[j] = eta0
            d.qvel[j] = hd.rotation(eta0[2]) @ nu0
        for k, i in enumerate(self.six):
            (x, y, yaw), (u, v, r) = vessels[i].eta0, vessels[i].nu0
            qa, da = self.coupling6.qadr[k], self.coupling6.dadr[k]
            d.qpos[qa:qa + 7] = (x, y, 0.0, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
            d.qvel[da:da + 6] = (np.cos(yaw) * u - np.sin(yaw) * v, np.sin(yaw) * u + np.cos(yaw) * v, 0.0, 0.0, 0.0, r)

    # --- actuation -----------------------------------------------------------------------------
    def held_tau(self, ctrl: np.ndarray, out: np.ndarray) -> None:
        """tau the commands ``ctrl`` hold (planar: B ctrl; 6-DOF: the thrust of the commanded speeds)."""
        if self.planar_only:
            _applied_tau(self.bmat, ctrl, self.actuator_ids, out)
            return
        self._planar_tau(ctrl, out)
        for k, i in enumerate(self.six):
            out[i] = self.propellers[k].wrench(ctrl[self.vessel_actuators[i]])

    def applied_tau(self, out: np.ndarray) -> None:
        """The tau applied now (planar: B ctrl; 6-DOF: the thrust wrench of the shaft speeds)."""
        d = self.data
        if self.planar_only:
            _applied_tau(self.bmat, d.ctrl, self.actuator_ids, out)
            return
        self._planar_tau(d.ctrl, out)
        for k, i in enumerate(self.six):
            out[i] = self.propellers[k].wrench(d.act[self.coupling6.aadr[k]])

    def _planar_tau(self, ctrl, out) -> None:
        if self.planar.size:
            part = np.empty((self.planar.size, 3))
            _applied_tau(self.coupling.bmat, ctrl, self.coupling.actuator_ids, part)
            out[self.planar] = part

    def ctrl(self) -> np.ndarray:
        """The actuators' ctrl (n, ka); a vessel with fewer actuators than ka is padded with 0."""
        ids = self.actuator_ids
        if self.planar_only:
            return self.data.ctrl[ids].copy()
        return np.where(ids >= 0, self.data.ctrl[np.maximum(ids, 0)], 0.0)

    def lumped_disturbance(self, tau: np.ndarray, out: np.ndarray) -> None:
        """Delta = eta'' - R(yaw) M^-1 tau (n, 3) from MuJoCo's qacc (call ``mj_forward`` first). A
        6-DOF row takes the world acceleration of its origin, its world z angular acceleration and M
        the surge-sway-yaw block of its 6x6 M (FLU): everything that planar model leaves out."""
        d = self.data
        if self.planar_only:
            _lumped_disturbance(d.qacc, d.qpos, self.coupling.dof, self.mass_inv, tau, out)
            return
        if self.planar.size:
            part = np.empty((self.planar.size, 3))
            _lumped_disturbance(d.qacc, d.qpos, self.coupling.dof, self.mass_inv[self.planar],
                                np.ascontiguousarray(tau[self.planar]), part)
            out[self.planar] = part
        R = np.empty(9)
        for k, i in enumerate(self.six):
            qa, da = self.coupling6.qadr[k], self.coupling6.dadr[k]
            mujoco.mju_quat2Mat(R, d.qpos[qa + 3:qa + 7])
            yaw = np.arctan2(R[3], R[0])
            acc = np.array([d.qacc[da], d.qacc[da + 1], R.reshape(3, 3)[2] @ d.qacc[da + 3:da + 6]])
            out[i] = acc - hd.rotation(yaw) @ (self.mass_inv[i] @ tau[i])

    # --- checks and environment ----------------------------------------------------------------
    def vessel_of_dof(self, dof: int) -> int | None:
        """The vessel owning MuJoCo dof ``dof``, or None."""
        for k, i in enumerate(self.planar):
            if self.coupling.dof[k] <= dof < self.coupling.dof[k] + 3:
                return int(i)
        for k, i in enumerate(self.six):
            if self.coupling6.dadr[k] <= dof < self.coupling6.dadr[k] + 6:
                return int(i)
        return None

    def exploded(self, limit: float):
        """(vessel, q, q') of the first vessel with a coordinate or velocity non-finite or beyond
        ``limit``, or None."""
        d = self.data
        q_at, v_at = self._checked  # every vessel's coordinates at once: the per-vessel rows only if one fails
        if (np.abs(d.qpos[q_at]) < limit).all() and (np.abs(d.qvel[v_at]) < limit).all():
            return None
        rows = []
        if self.planar.size:
            qidx = self.coupling.dof[:, None] + np.arange(3)
            q, v = d.qpos[qidx], d.qvel[qidx]
            bad = ~(np.abs(q) < limit).all(1) | ~(np.abs(v) < limit).all(1)
            rows += [(int(self.planar[k]), q[k], v[k]) for k in np.flatnonzero(bad)]
        for k, i in enumerate(self.six):
            qa, da = self.coupling6.qadr[k], self.coupling6.dadr[k]
            q, v = d.qpos[qa:qa + 7], d.qvel[da:da + 6]
            if not ((np.abs(q) < limit).all() and (np.abs(v) < limit).all()):
                rows.append((int(i), q, v))
        return min(rows, key=lambda row: row[0]) if rows else None

    @functools.cached_property
    def _checked(self) -> tuple[np.ndarray, np.ndarray]:
        """The qpos and qvel addresses :meth:`exploded` checks (planar: 3 each; 6-DOF: 7 and 6)."""
        q, v = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        if self.planar.size:
            q.append((self.coupling.dof[:, None] + np.arange(3)).ravel())
            v.append(q[-1])
        if self.six.size:
            q.append((np.asarray(self.coupling6.qadr)[:, None] + np.arange(7)).ravel())
            v.append((np.asarray(self.coupling6.dadr)[:, None] + np.arange(6)).ravel())
        return np.concatenate(q).astype(np.int64), np.concatenate(v).astype(np.int64)

    def update_environment(self, environment, t: float, dt: float, eta, nu) -> None:
        """Refresh current and held forces (``Environment.update``) into both couplings."""
        if self.planar_only:
            environment.update(t, dt, eta, nu, self.coupling)
            return
        if self.fleet_fields is None:  # built on the first period: the run's environment is fixed
            self.fleet_fields, self.seas6 = _FleetFields(self.n), self._seas6(environment)
            self.wind6 = self._wind6(environment)
        fleet = self.fleet_fields
        environment.update(t, dt, eta, nu, fleet)
        if self.coupling is not None:
            self.coupling.current[:] = fleet.current[self.planar]
            self.coupling.external_force[:] = fleet.external_force[self.planar]
        vc = fleet.current[self.six]   # world (z up) -> NED [V_c, beta_c]
        self.coupling6.current[:, 0] = np.hypot(vc[:, 0], vc[:, 1])
        self.coupling6.current[:, 1] = np.arctan2(-vc[:, 1], vc[:, 0])
        if self.seas6 or self.wind6:
            self._forces6(t, fleet.external_force[self.six])

    def _wind6(self, environment) -> bool:
        """Whether a wind acts on a 6-DOF vessel."""
        from usv_mj.environment.wind import Wind  # noqa: PLC0415
        six = set(self.six.tolist())
        return any(isinstance(model, Wind) and six & set(np.asarray(index).tolist())
                   for model, index in environment.forces)

    def _seas6(self, environment) -> list:
        """(Waves6, rows of coupling6) of every sea acting on 6-DOF vessels."""
        from usv_mj.environment.waves import Waves  # noqa: PLC0415
        from usv_mj.environment.waves6 import Waves6  # noqa: PLC0415
        row = {int(i): k for k, i in enumerate(self.six)}
        out = []
        for model, index in environment.forces:
            rows = np.array([row[int(i)] for i in index if int(i) in row], dtype=np.int64)
            if isinstance(model, Waves) and rows.size:
                out.append((Waves6(model, [self.strips[k] for k in rows]), rows))
        return out

    def _forces6(self, t: float, planar) -> None:
        """The 6-DOF vessels' external wrench (FRD, about the CO), into ``coupling6.external_force``
        (in place: the callback holds its address): each sea's strip wrench
        (:class:`usv_mj.environment.waves6.Waves6`) plus the wind's planar load. ``planar`` (m, 3)
        are those vessels' rows of what ``Environment.update`` wrote: body FLU [X, Y, N] of the wind
        (Fossen 2021 Sec. 10.1.2 on the vessel's [wind] areas), mirrored to FRD, the surge and sway
        loads acting at the heights H_F, H_L of [wind] above the CO (r x F with r = (0, 0, -H)):
        [X, -Y, 0, H_L (-Y), -H_F X, -N]; the sea's box rows carry no planar load for
        them (``BoxHull.planar_loads``). The sea's components are in the world frame (z up) the
        planar hulls and the rendered surface use; Waves6 takes NED poses and maps them to that
        frame itself (y_world = -y_NED, theta_NED = -theta)."""
        ext = self.coupling6.external_force
        ext[:] = 0.0
        if self.wind6:
            h = self.wind_heights
            ext[:, 0], ext[:, 1], ext[:, 5] = planar[:, 0], -planar[:, 1], -planar[:, 2]
            ext[:, 3], ext[:, 4] = h[:, 1] * -planar[:, 1], -h[:, 0] * planar[:, 0]
        if not self.seas6:
            return
        e6, v6 = self._state6()
        e6, v6 = e6 * _TO_NED, v6 * _TO_NED
        for sea, rows in self.seas6:
            ext[rows] += sea.force6(t, e6[rows], v6[rows])

    def set_disturbance(self, harmonic: list) -> None:
        """Each vessel's analytic disturbance (planar vessels only; scenario.py refuses the others)."""
        if self.coupling is not None:
            self.coupling.set_disturbance(harmonic if self.planar_only else [harmonic[i] for i in self.planar])


_TO_NED = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])  # world z up / body FLU -> NED / FRD, per component


class _FleetFields:
    """Fleet-wide current (n, 2) [m/s, world] and external force (n, 3), what Environment.update writes."""

    def __init__(self, n: int):
        self.current, self.external_force = np.zeros((n, 2)), np.zeros((n, 3))


def _actuators(v) -> tuple[str, ...]:
    if v.definition.dynamics == "otter_6dof":
        return PROPELLERS
    return v.definition.actuator_names(v.actuators.kind, getattr(v.actuators, "layout", None))


def build_plant(scenario, generalized: np.ndarray) -> Plant:
    """The plant of ``scenario``; ``generalized``: indices of vessels on generalized-force motors."""
    vessels = [SceneVessel(name=v.name, definition=v.definition, params=v.hull, actuators=_actuators(v))
               for v in scenario.vessels]
    obstacles = [Obstacle(name=o.name, kind=o.kind, pos=o.pos, radius=o.radius, size=o.size, height=o.height,
                          yaw=np.deg2rad(o.yaw_deg)) for o in scenario.obstacles]
    six = np.array([i for i, v in enumerate(scenario.vessels) if v.definition.dynamics == "otter_6dof"], dtype=np.int64)
    planar = np.array([i for i in range(len(vessels)) if i not in set(six.tolist())], dtype=np.int64)
    sim = scenario.simulation
    # Planar hulls first in the model: their qpos and dof addresses then coincide (read_state, the
    # coupling and the compiled loop index both by dof); a free joint (7 qpos, 6 dof) after them.
    model = build_scene([vessels[i] for i in (*planar, *six)], obstacles, timestep=sim.timestep,
                        integrator=sim.integrator)
    names = actuator_names(model)
    actuators = [vessel_actuators(model, v.name, v.actuators, names) for v in vessels]
    hulls = [v.hull for v in scenario.vessels]
    coupling = _coupling(model, [vessels[i].name for i in planar], [hulls[i] for i in planar],
                         [actuators[i] for i in planar]) if planar.size else None
    plant = Plant(model, mujoco.MjData(model), coupling, [v.name for v in vessels], hulls, actuators,
                  planar=planar, six=six)
    plant.strips = [scenario.vessels[i].definition.waves for i in six]
    winds = [scenario.vessels[i].definition.wind for i in six]
    plant.wind_heights = np.array([[w.H_F, w.H_L] if w is not None else [0.0, 0.0] for w in winds]).reshape(-1, 2)
    _fleet_arrays(plant)
    if generalized.size and not np.allclose(plant.bmat[generalized][..., :3], np.eye(3)):
        raise ValueError("generalized-force actuators do not map to [X, Y, N] one to one")
    return plant


def _coupling(model, names, hulls, actuators) -> HydroCoupling:
    # The coupling measures actuator transmissions on fresh MjData, every vessel at the origin:
    # n (n - 1) hull contacts there (10^6 for 1000 vessels; MuJoCo's arena runs out) that
    # no transmission depends on, so contacts are off while it measures.
    flags = model.opt.disableflags
    model.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_CONTACT
    try:
        return HydroCoupling(model, names, hulls, actuators)
    finally:
        model.opt.disableflags = flags


def _fleet_arrays(plant: Plant) -> None:
    """Fleet-wide actuator ids, B and M^-1; a fleet of planar vessels keeps the coupling's own arrays."""
    model, six = plant.model, plant.six
    plant.vessel_actuators = [np.array([model.actuator(a).id for a in acts], dtype=np.int64) for acts in plant.actuators]
    if plant.planar_only:
        c = plant.coupling
        plant.actuator_ids, plant.bmat = c.actuator_ids, c.bmat
        plant.mass_inv = np.linalg.inv(hd.mass_matrix(hd.FleetParams(tuple(plant.hulls))))
        return
    from usv_mj.coupling6 import Coupling6  # noqa: PLC0415  (compiles the 6-DOF callback)
    plant.coupling6 = Coupling6(model, [f"{plant.names[i]}_" for i in six], [plant.hulls[i] for i in six])
    plant.propellers = [PropellerAllocation(plant.hulls[i]) for i in six]
    ka = max(len(a) for a in plant.vessel_actuators)
    plant.actuator_ids = np.full((plant.n, ka), -1, dtype=np.int64)
    plant.bmat = np.zeros((plant.n, 3, ka))
    plant.mass_inv = np.zeros((plant.n, 3, 3))
    for i, ids in enumerate(plant.vessel_actuators):
        plant.actuator_ids[i, :len(ids)] = ids
    for k, i in enumerate(plant.planar):
        plant.bmat[i, :, :plant.coupling.ka] = plant.coupling.bmat[k]
        plant.mass_inv[i] = np.linalg.inv(hd.mass_matrix(plant.hulls[i]))
    flu = np.diag([1.0, -1.0, -1.0])
    for i in six:
        block = plant.hulls[i].M[np.ix_((0, 1, 5), (0, 1, 5))]
        plant.mass_inv[i] = np.linalg.inv(flu @ block @ flu)
