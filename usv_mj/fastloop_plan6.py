"""When and how a fleet of 6-DOF vessels runs its control periods in
:func:`usv_mj.fastloop_plant6.otter_block`.

:func:`plant_loop6` (``Simulation._compiled_block``'s choice for a fleet that is not planar-only,
where :func:`usv_mj.fastloop_plan.plant_loop` is for planar ones) returns a :class:`PlantLoop6` if the compiled loop covers the simulation, else None
(the Python loop runs, the reference). It covers a fleet of 6-DOF vessels only (no planar hull:
``mixed_fleet`` stays in Python), in one group, observer ``none``, no sensors, no generalized
forces; references precomputed or observed (LOS/ILOS/ALOS guidance, as usv_mj/fastloop_guidance.py
covers them); laws: Fossen's heading autopilot or the ``autopilot`` law on ``propellers`` actuators
(any ``astern``), or an open-loop shaft-speed schedule on two propellers; at most one current (as
usv_mj/fastloop_plan.py covers it: varying or not, its gradient for one vessel or zero) and at
most one sea (its 6-DOF strip wrench, usv_mj/environment/waves6.py); no wind.

:class:`PlantLoop6` has :class:`usv_mj.fastloop_plan.PlantLoop`'s Python side (``call``, ``draw``,
``used``, ``step_control``, ``run``), so ``Simulation.run`` and
:func:`usv_mj.fastloop_records.run_records` drive it as they drive the planar loop;
:class:`Records6` adds the 6-DOF state (eta6, nu6) to the block's records.
"""
from __future__ import annotations

import types

import numpy as np

from usv_mj.actuation import PropellerAllocation
from usv_mj.controllers.autopilot import HeadingAutopilot as Autopilot
from usv_mj.controllers.heading_autopilot import HeadingAutopilotController
from usv_mj.compose import _NoObserver
from usv_mj.controllers.open_loop import PropellerOpenLoop
from usv_mj.environment.waves import Waves
from usv_mj.environment.waves6 import Waves6
from usv_mj.fastloop import _OFF_NCON, _OFF_TIME
from usv_mj.fastloop_plan import PlantLoop, _need, _NotCovered
from usv_mj.fastloop_records import Records
from usv_mj.observers.none import NoObserver

_I = np.int64
# The "autopilot" law's state types (controllers/autopilot.py kernel_spec), for the laws that do not run it.
_CTL = (np.zeros(14), np.zeros((1, 21)), np.zeros((1, 7)), np.zeros((1, 3, 3)), np.zeros((1, 6)), np.zeros((1, 5)),
        np.zeros((1, 1, 3)), np.zeros((1, 1)), np.zeros((3, 1)), np.zeros((3, 1)), np.zeros((4, 1)), np.zeros(1))


def plant_loop6(sim) -> "PlantLoop6 | None":
    """The compiled loop of a 6-DOF fleet, or None if it does not cover ``sim``."""
    if not sim.allow_compiled:
        return None
    try:
        return PlantLoop6(sim)
    except _NotCovered:
        return None


class Records6(Records):
    """:class:`usv_mj.fastloop_records.Records` with eta6, nu6 (capacity, 2, n, 6) (``Plant.state6``)."""

    def __init__(self, sim, capacity: int):
        super().__init__(sim, capacity)
        self.six = np.zeros((capacity, 2, sim.n, 6))

    def logs(self, phase: int, every: int) -> tuple:
        return (*super().logs(phase, every), self.six)

    def block(self, m: int, table: np.ndarray):
        t, out = super().block(m, table)
        keys = list(out)
        at = keys.index("ctrl") + 1  # Simulation.log_record's order: ..., ctrl, eta6, nu6, internals
        six = {"eta6": self.six[:m, 0].copy(), "nu6": self.six[:m, 1].copy()}
        return t, {**{k: out[k] for k in keys[:at]}, **six, **{k: out[k] for k in keys[at:]}}


class PlantLoop6(PlantLoop):
    """The packed 6-DOF plant of one Simulation and the Python side of its blocks."""

    records_type = Records6  # Simulation.run builds the run's records with it

    def __init__(self, sim):  # noqa: PLR0915 (PlantLoop's planar packing is not run)
        from usv_mj.fastloop_kernels import BLAS_OK  # noqa: PLC0415
        plant, n = sim.plant, sim.n
        _need(BLAS_OK and plant.planar.size == 0 and np.array_equal(plant.six, np.arange(n)))
        _need(len(sim.groups) == 1 and not sim._has_sensors and not sim._needs_truth
              and not len(sim.generalized) and sim.generalized_limits is None)
        _need(type(sim.groups[0].observer) in (NoObserver, _NoObserver) and sim.actuator_ids.shape[1] == 2)
        self.sim = sim
        self.mode = self._mode(sim)
        self.ves = self._vessels(sim)
        env = sim.environment
        _need(all(type(m) is Waves for m, _ in env.forces) and len(env.forces) <= 1)
        currents_only = types.SimpleNamespace(environment=types.SimpleNamespace(currents=env.currents, forces=[]),
                                              rng=sim.rng)
        self.cur, wnd, wav = self._fields(currents_only, sim.control_dt)  # the planar loop's current packing
        self.sea = self._sea(sim)
        self.fld = (bool(env.currents or env.forces), np.zeros((n, 2)), np.zeros((n, 3)), self.cur, wnd, wav,
                    plant.coupling6.current, self.sea)
        self.per_period = 2 * self.cur[6]
        self.work = np.zeros((5, n, 3))
        self.gui = self._guidance(sim)  # observed references: LOS/ILOS/ALOS guidance (usv_mj/fastloop_guidance.py)
        _need(sim.reference_table.precomputable or self.gui.on)
        self.state = np.zeros((n, 4))  # the autopilots' z, psi_d, r_d, a_d
        d = sim.data
        self.mj = (d.qpos, d.qvel, d.ctrl, d.qacc, d.act, d._address + _OFF_TIME, d._address + _OFF_NCON)
        self.addrs = (sim.model._address, d._address)
        self._no_logs = Records6(sim, 0).logs(1, 1 << 62)

    @staticmethod
    def _mode(sim) -> int:
        """0: Fossen's heading autopilot, 2: the "autopilot" law, both on every vessel's propellers;
        1: a shaft-speed schedule."""
        c = sim.groups[0].controller
        if type(c) in (HeadingAutopilotController, Autopilot):
            _need([i for i, _, _ in sim.thrusters] == list(range(sim.n)))
            return 0 if type(c) is HeadingAutopilotController else 2
        _need(type(c) is PropellerOpenLoop and not sim.thrusters and c.schedule.speeds.shape[1] == 2)
        return 1

    def _vessels(self, sim) -> tuple:
        """The free joints' addresses, propellers' ctrl ids and act addresses, the wrench and
        allocation numbers, and scratch (indices as usv_mj/fastloop_plant6.py reads them)."""
        plant, n = sim.plant, sim.n
        c6 = plant.coupling6
        prop = np.array([[p.k_pos, p.k_neg, p.l1, p.l2, p.n_min, p.n_max] for p in plant.propellers], dtype=float)
        vact = np.array([np.asarray(ids) for ids in plant.vessel_actuators], dtype=_I).reshape(n, 2)
        allocs = [self._allocation(drive) for _, _, drive in sim.thrusters]
        _need(all(np.array_equal(ids, vact[i]) for i, ids, _ in sim.thrusters))
        alloc = np.array([[a.n_min, a.n_max, a.k_pos / a.k_neg, a.astern == "k_neg"] for a in allocs],
                         dtype=float).reshape(len(allocs), 4)
        binv = np.ascontiguousarray(np.array([a.B_inv for a in allocs], dtype=float).reshape(len(allocs), 2, 2))
        if not allocs:
            alloc, binv = np.zeros((n, 4)), np.zeros((n, 2, 2))
        z = np.zeros
        return (np.ascontiguousarray(c6.qadr, dtype=_I), np.ascontiguousarray(c6.dadr, dtype=_I),
                np.ascontiguousarray(c6.aadr, dtype=_I), vact, prop, alloc, z((n, 6)), z((n, 6)), binv,
                z(2), z(2), z(9), z(9), z(3), z(3), np.ascontiguousarray(sim.actuator_ids, dtype=_I), z((n, 3)))

    def _sea(self, sim) -> tuple:
        """sea6's ``sea``: the one sea's 6-DOF strip wrench (Plant._seas6: Waves6 of the vessels' strips),
        its components packed per vessel row (refreshed by :meth:`_pack_sea` before every block)."""
        plant = sim.plant
        ext = plant.coupling6.external_force
        if not sim.environment.forces:
            return False, np.zeros(0, _I), np.zeros((0, 9, 1)), np.zeros((0, 4, 1)), np.zeros(6), ext
        model, index = sim.environment.forces[0]
        rows = np.asarray(index, dtype=_I)
        try:
            w6 = Waves6(model, [plant.strips[k] for k in rows])
        except TypeError:  # a vessel without strips
            raise _NotCovered from None
        elem = [np.asarray(e, dtype=float) for e in w6.elements]
        _need(len({e.shape for e in elem}) == 1)
        self._w6 = w6
        return True, rows, np.zeros((len(rows),) + w6.packed()[0].shape), np.ascontiguousarray(np.stack(elem)), \
            np.zeros(6), ext

    def _pack_sea(self) -> None:
        """The sea's components as Waves6.packed has them now (it rebuilds them when the sea's arrays change)."""
        if self.sea[0]:
            packed = self.sea[2]
            for m, comp in enumerate(self._w6.packed()):
                packed[m] = comp

    @staticmethod
    def _allocation(drive) -> PropellerAllocation:
        """The PropellerAllocation a ``propellers`` drive (``PropellerAllocation.drive``) calls."""
        cells = [c.cell_contents for c in (getattr(drive, "__closure__", None) or ())]
        found = [c for c in cells if type(c) is PropellerAllocation]
        _need(len(found) == 1)
        return found[0]

    def _law(self) -> tuple:
        """otter_block's ``law``: mode, times, values (rows, k), gains, state, internals psi_d, r_d."""
        c, n = self.sim.groups[0].controller, self.sim.n
        if self.mode == 1:
            return 1, c.schedule.times, c.schedule.speeds, np.zeros(9), self.state, np.zeros(n), np.zeros(n), 0.0, _CTL
        if self.mode == 2:
            return 2, np.zeros(1), np.zeros((1, 1)), np.zeros(9), self.state, np.zeros(n), np.zeros(n), float(c.dt), \
                c.kernel_spec()[1]
        law, s = c.laws[0], c.spec
        gains = np.array([s.tau_X, law.Kp, law.Kd, law.Ki, law.dt, s.w_d ** 3, (2 * s.zeta_d + 1) * s.w_d ** 2,
                          (2 * s.zeta_d + 1) * s.w_d, law.r_max], dtype=float)
        return (0, np.ascontiguousarray(c.times, dtype=float), np.ascontiguousarray(c.psi_refs[:, None], dtype=float),
                gains, self.state, c.internals["psi_d"], c.internals["r_d"], 0.0, _CTL)

    # --- the Python objects' state <-> the packed arrays -------------------------------------
    def _pull(self) -> None:
        if self.mode == 0:
            for i, law in enumerate(self.sim.groups[0].controller.laws):
                self.state[i] = law.z, law.psi_d, law.r_d, law.a_d
        if self.cur[0]:
            model = self.sim.environment.currents[0][0]
            self.cur[2][:] = model._dv, model._db

    def _push(self) -> None:
        if self.mode == 0:
            for i, law in enumerate(self.sim.groups[0].controller.laws):
                law.z, law.psi_d, law.r_d, law.a_d = (float(v) for v in self.state[i])
        if self.cur[0]:
            model = self.sim.environment.currents[0][0]
            model._dv, model._db = float(self.cur[2][0]), float(self.cur[2][1])

    def call(self, periods: int, substeps: int, skip: int, row: int, xi, logs=None) -> tuple[int, int, int]:
        """otter_block over ``periods`` (as PlantLoop.call); returns (periods completed, why, records)."""
        from usv_mj.fastloop_plant6 import otter_block  # noqa: PLC0415
        sim = self.sim
        self._pull()
        self._pack_sea()
        table = sim.reference_table.table
        if self.gui.on:  # the guidance's table of the block's clock instants, its rows for the observed references
            table, row = self.gui.before(periods, skip >= 1, substeps)
        self.table = table  # the records' eta_d, eta_d_dot rows index it
        got = otter_block(self.addrs, self.mj, periods, substeps, skip, self.ves, self._law(),
                          sim.groups[0].observer.delta_hat, self.work, sim.delta_hat, sim.tau, sim._held,
                          sim.tv, self.fld, table, row, self.gui.args, xi, self._no_logs if logs is None else logs)
        if self.gui.on:
            self.gui.after()
        self._push()
        return got
