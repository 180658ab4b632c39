"""When and how a Simulation runs its control periods in :func:`usv_mj.fastloop_plant.plant_block`.

:func:`plant_loop` returns a :class:`PlantLoop` for a simulation the compiled plant loop covers
(every group's observer and controller have kernels -- several groups only when the kernels are
importable, as a generated module, usv_mj/fastloop_cache.py -- references from the precomputed
table, or observed ones: LOS/ILOS/ALOS guidance and measured-leader formations, usv_mj/fastloop_guidance.py;
a truth-fed observer, with one group, gets the true Delta
through mj_forward as in the Python loop) and None otherwise. It
covers generalized forces with or without limits, thrusters (every thruster vessel with the same
number k of them), navigation sensors without ``wrap_heading``, at most one current (varying or
not; its gradient evaluated for one vessel, or zero), one wind (any gust model) and one sea (on any
vessels; a group of vessels with one hull takes numpy's matrix products, usv_mj/fastloop_kernels.py
wave_forces). Anything else stays in the Python loop, the reference.

Random numbers: the Python loop draws, per control period, 10 standard normals per sensor vessel
(in vessel order), then 2 for a varying current, then 1 for a Gauss-Markov gust, all from the one
scenario Generator. A block draws them all beforehand in one call, which numpy's generators
fill in the same order (the same stream); a block that ends early on a contact rewinds the
generator and redraws only what it used.
"""
from __future__ import annotations

import math

import numpy as np

from usv_mj.environment.current import Current
from usv_mj.environment.waves import Waves
from usv_mj.environment.wind import Wind
from usv_mj.fastloop_records import Records
from usv_mj.sensors import Sensors

_I = np.int64


def _empty(*shape):
    return np.zeros(shape)


def plant_loop(sim) -> "PlantLoop | None":
    """The compiled plant loop for ``sim``, or None if it does not cover the simulation."""
    from usv_mj.fastloop_kernels import BLAS_OK  # noqa: PLC0415
    if (not BLAS_OK or not sim.allow_compiled
            or not sim.plant.planar_only or (len(sim.groups) > 1 and sim._needs_truth)):
        return None
    if not all(hasattr(g.observer, "kernel_spec") and hasattr(g.controller, "kernel_spec") for g in sim.groups):
        return None
    try:
        return PlantLoop(sim)
    except _NotCovered:
        return None


class _NotCovered(Exception):
    pass


def _need(condition):
    if not condition:
        raise _NotCovered


class PlantLoop:
    """The packed plant of one Simulation and the Python side of its blocks."""

    def __init__(self, sim):
        self.sim = sim
        n, dt = sim.n, sim.control_dt
        _need(sim.actuator_ids.shape[1] == 3 or not len(sim.generalized))
        self.gen = self._generalized(sim)
        self.thr = self._thrusters(sim, dt)
        self.sen = self._sensors(sim)
        self.cur, self.wnd, self.wav = self._fields(sim, dt)
        self.per_period = 10 * len(self.sen[0]) + 2 * self.cur[6] + (self.wnd[2] == 2)
        self.work = np.zeros((5, n, 3))
        self.orc = self._oracle(sim)
        self.gui = self._guidance(sim)  # observed references (usv_mj/fastloop_guidance.py)
        self.ctrl_index = np.ascontiguousarray(sim.actuator_ids, dtype=_I)
        self._no_logs = Records(sim, 0).logs(1, 1 << 62)
        self._bind()

    # --- packing ----------------------------------------------------------------------------
    @staticmethod
    def _oracle(sim):
        """The truth-fed observer's delta_true (its kernel state, written before every update)."""
        if not sim._needs_truth:
            return False, np.zeros((sim.n, 3, 3)), np.zeros((sim.n, 3))
        observer = sim.groups[0].observer
        truth = getattr(observer, "delta_true", None)
        _need(truth is not None and any(a is truth for a in observer.kernel_spec()[1]))
        return True, np.ascontiguousarray(sim.plant.mass_inv), truth

    @staticmethod
    def _guidance(sim):
        """LOS guidance and measured-leader formations (usv_mj/fastloop_guidance.py)."""
        from usv_mj.fastloop_guidance import Guidance  # noqa: PLC0415
        gui = Guidance(sim)
        _need(gui.covered)
        return gui

    @staticmethod
    def _generalized(sim):
        limits = sim.generalized_limits
        lim = np.ascontiguousarray(limits, dtype=float) if limits is not None else _empty(len(sim.generalized), 3)
        return np.asarray(sim.generalized, dtype=_I), lim, limits is not None

    @staticmethod
    def _thrusters(sim, dt):
        ones = [getattr(drive, "actuation", None) for _, _, drive in sim.thrusters]
        _need(all(o is not None for o in ones))
        ks = {o.layout.k for o in ones}
        _need(len(ks) <= 1 and all(sim.actuator_ids.shape[1] == k for k in ks))
        k = ks.pop() if ks else 1
        stack = (lambda f, shape: np.array([f(o) for o in ones], dtype=float).reshape((len(ones),) + shape))
        al = [o.allocator for o in ones]
        p = 3 ** k
        lay = lambda name: stack(lambda o: getattr(o.layout, name), (k,))  # noqa: E731
        self_ = (np.array([i for i, _, _ in sim.thrusters], dtype=_I), stack(lambda o: o.allocator.weights, (3,)),
                 np.array([a._gain for a in al]).reshape(len(al), p, k, 3), stack(lambda o: o.allocator._offset, (p, k)),
                 stack(lambda o: o.allocator._gain_flat, (3, p * k)), stack(lambda o: o.allocator._A, (3, k)),
                 lay("f_min"), lay("f_max"), np.array([a._tol for a in al], dtype=float),
                 lay("k_forward"), lay("k_reverse"), lay("n_max"),
                 stack(lambda o: np.exp(-dt / o.layout.time_constant), (k,)),
                 stack(lambda o: o.layout.rate_limit * dt, (k,)),
                 np.array([o.dynamics is not None for o in ones], dtype=np.bool_), _empty(len(ones), k),
                 _empty(3), _empty(p * k), _empty(k), _empty(k))
        return self_

    @staticmethod
    def _sensors(sim):
        pairs = [(i, s) for i, s in enumerate(sim.sensors) if s is not None]
        _need(all(type(s) is Sensors and s.n == 1 and not s.params.wrap_heading and s._rng is sim.rng
                  for _, s in pairs))
        cap = max([s.params.buffer for _, s in pairs], default=2)
        m = len(pairs)
        return (np.array([i for i, _ in pairs], dtype=_I), np.full((m, cap), -np.inf), _empty(m, cap, 6),
                _empty(m, 2), _empty(m, 4), np.array([s._white for _, s in pairs]).reshape(m, 6),
                np.array([s._walk for _, s in pairs]).reshape(m, 4),
                np.array([s.params.latency for _, s in pairs], dtype=float),
                np.array([s.params.buffer for _, s in pairs], dtype=_I), _empty(6))

    def _fields(self, sim, dt):
        env = sim.environment
        _need(len(env.currents) <= 1)
        cur = (False, np.zeros(0, _I), _empty(2), _empty(8), _empty(2, 2), _empty(2), False, _empty(2), _empty(2))
        if env.currents:
            model, index = env.currents[0]
            p = model.params
            _need(type(model) is Current and (len(index) == 1 or not p.gradient.any())
                  and (not p.varying or model._rng is sim.rng))
            phi = math.exp(-dt / p.time_constant) if p.varying else 0.0
            gain = math.sqrt(max(0.0, 1.0 - phi * phi))
            params = np.array([p.speed, p.direction, p.speed_sigma, p.direction_sigma, *p.speed_limits, phi, gain])
            cur = (True, np.asarray(index, _I), _empty(2), params, np.ascontiguousarray(p.gradient),
                   np.ascontiguousarray(p.origin), bool(p.varying and dt > 0), _empty(2), _empty(2))
        winds = [(m, i) for m, i in env.forces if isinstance(m, Wind)]
        seas = [(m, i) for m, i in env.forces if isinstance(m, Waves)]
        _need(len(winds) <= 1 and len(seas) <= 1 and len(winds) + len(seas) == len(env.forces))
        order = np.array([1 if isinstance(m, Wind) else 2 for m, _ in env.forces] or [0], dtype=_I)
        return cur, self._wind(winds, dt, order, sim), self._waves(seas, order)

    @staticmethod
    def _wind(winds, dt, order, sim):
        if not winds:
            return (order, np.zeros(0, _I), 0, _empty(1), _empty(1), _empty(1), _empty(1), _empty(5),
                    _empty(0, 3), _empty(1))
        w, index = winds[0]
        _need(type(w) is Wind and (w.gusts != "gauss_markov" or w._rng is sim.rng))
        mode = {"harris": 1, "norsok": 1, "gauss_markov": 2}.get(w.gusts, 0)
        phi = math.exp(-dt / w.time_constant)
        rows = w._hull_rows
        hulls = [w.hulls[0]] * len(index) if rows[0] is None else [
            w.hulls[next(h for h, r in enumerate(rows) if m in r)] for m in range(len(index))]
        coef = np.array([[-(0.5 * h.rho_air) * h.c_x * h.A_F, -(0.5 * h.rho_air) * h.c_y * h.A_L,
                          -h.rho_air * h.c_n * h.A_L * h.L_oa] for h in hulls]).reshape(len(hulls), 3)
        spectral = mode == 1
        omega = w._omega if spectral else _empty(1)
        return (order, np.asarray(index, _I), mode, np.ascontiguousarray(omega),
                np.ascontiguousarray(w.phase if spectral else _empty(1)),
                np.ascontiguousarray(w.amplitude if spectral else _empty(1)), np.array([w._gm]),
                np.array([phi, w.gust_sigma * math.sqrt(1.0 - phi * phi), w.speed, math.cos(w.direction),
                          math.sin(w.direction)]), coef, _empty(len(omega)))

    @staticmethod
    def _waves(seas, order):
        """fields' ``wav``: the sea's vessels, components (7, K), per hull group its pressure (3, K),
        drift (K,) and box [L, B, L B, B L^2 / 2, L B^2 / 2] terms, flags, the loads' scratch (3,),
        then the groups' vessels (in Waves' per-hull order) and their offsets, and the groups' scratch
        (fastloop_kernels.wave_forces: numpy's (m, K) @ (K,) products)."""
        if not seas:
            return (np.zeros(0, _I), _empty(7, 1), _empty(0, 3, 1), _empty(0, 1), _empty(0, 5), np.zeros(2, np.bool_),
                    _empty(3), np.zeros(0, _I), np.zeros(1, _I), _empty(5, 1, 1), _empty(1), _empty(1, 3))
        sea, index = seas[0]
        _need(type(sea) is Waves and all(h.planar_loads for h in sea.hulls))
        index = np.asarray(index, _I)
        groups = [np.arange(len(index))] if sea._hull_rows[0] is None else [np.asarray(r, _I) for r in sea._hull_rows]
        comp = np.array([sea.omega, sea.k, sea._cos, sea._sin, sea._kx, sea._ky, sea.phase])
        hull = np.array([[h.L, h.B, h.L * h.B, 0.5 * h.B * h.L ** 2, 0.5 * h.L * h.B ** 2] for h in sea.hulls])
        most, k = max(len(g) for g in groups), comp.shape[1]
        return (index, comp, np.ascontiguousarray(np.stack(sea._fk)), np.ascontiguousarray(np.stack(sea._drift)), hull,
                np.array([sea.first_order, sea.drift]), _empty(3),
                np.ascontiguousarray(index[np.concatenate(groups)]), np.cumsum([0] + [len(g) for g in groups]).astype(_I),
                _empty(5, most, k), _empty(most), _empty(most, 3))

    # --- the Python objects' state <-> the packed arrays -------------------------------------
    def _pull(self) -> None:
        sim, thr, sen, cur, wnd = self.sim, self.thr, self.sen, self.cur, self.wnd
        for q, (_, _, drive) in enumerate(sim.thrusters):
            if drive.actuation.dynamics is not None:
                thr[15][q] = drive.actuation.dynamics.shaft_speed[0]
        for s, i in enumerate(sen[0]):
            obj, cap = sim.sensors[i], sen[8][s]
            sen[1][s, :cap], sen[2][s, :cap] = obj._times, obj._samples[:, 0]
            sen[3][s] = obj._head, np.nan if obj._t_last is None else obj._t_last
            sen[4][s] = obj.bias[0]
        if cur[0]:
            model = sim.environment.currents[0][0]
            cur[2][:] = model._dv, model._db
        if len(wnd[1]):
            wnd[6][0] = self._wind_model()._gm

    def _push(self) -> None:
        sim, thr, sen, cur, wnd = self.sim, self.thr, self.sen, self.cur, self.wnd
        for q, (_, _, drive) in enumerate(sim.thrusters):
            if drive.actuation.dynamics is not None:
                drive.actuation.dynamics.shaft_speed = thr[15][q][None].copy()
        for s, i in enumerate(sen[0]):
            obj, cap = sim.sensors[i], sen[8][s]
            obj._times[:], obj._samples[:, 0] = sen[1][s, :cap], sen[2][s, :cap]
            obj._head, t_last = int(sen[3][s, 0]), float(sen[3][s, 1])
            obj._t_last = None if math.isnan(t_last) else t_last
            obj.bias[0] = sen[4][s]
        if cur[0]:
            model = sim.environment.currents[0][0]
            model._dv, model._db = float(cur[2][0]), float(cur[2][1])
        if len(wnd[1]):
            self._wind_model()._gm = float(wnd[6][0])

    def _wind_model(self):
        return next(m for m, _ in self.sim.environment.forces if isinstance(m, Wind))

    # --- one log period ------------------------------------------------------------------------
    def _bind(self):
        """The block specialized to this group's kernels (disk-cached), and the laws' arguments."""
        from usv_mj.fastloop_cache import specialized, specialized_groups  # noqa: PLC0415
        from usv_mj.fastloop_plant import plant_block  # noqa: PLC0415
        specs = [(g.observer.kernel_spec(), g.controller.kernel_spec()) for g in self.sim.groups]
        if len(specs) > 1:  # several groups: only as a generated module (the kernels are its globals)
            self._block = specialized_groups(plant_block, [(o[0], c[0]) for o, c in specs])
            _need(self._block is not None)
            self._laws = (self._groups(specs),)
            return
        (obs_kernel, obs_state), (ctl_kernel, ctl_state) = specs[0]
        cached = specialized(plant_block, obs_kernel, ctl_kernel)
        self._block = cached or plant_block
        self._laws = (obs_state, ctl_state) if cached else (obs_kernel, obs_state, ctl_kernel, ctl_state)

    def _groups(self, specs):
        """Per group: vessel rows, scratch eta, nu, tau_applied, ref, Delta_hat, tau, and the laws' states."""
        out = []
        for g, ((_, obs_state), (_, ctl_state)) in zip(self.sim.groups, specs):
            m = len(g.index)
            out.append((np.asarray(g.index, dtype=_I), *(np.zeros((m, 3)) for _ in range(3)), np.zeros((m, 3, 3)),
                        np.zeros((m, 3)), np.zeros((m, 3)), obs_state, ctl_state))
        return tuple(out)

    def call(self, periods: int, substeps: int, skip: int, row: int, xi, logs=None) -> tuple[int, int, int]:
        """plant_block over ``periods`` (``skip``: 1 the first period's control step is done, 2
        its record too); ``logs`` (usv_mj/fastloop_records.py) makes it record at log instants.
        Returns (periods completed, why it stopped, records written)."""
        sim = self.sim
        self._pull()
        table = sim.reference_table.table
        if self.gui.on:  # the table of the guidance's predicted clock instants, its rows for the observed references
            table, row = self.gui.before(periods, skip >= 1, substeps)
        self.table = table  # the records' eta_d, eta_d_dot rows index it
        got = self._block(sim.model._address, sim.data._address, periods, substeps, skip, sim.control_dt,
                          sim.coupling.dof, sim.bmat, self.ctrl_index, table, row, *self._laws,
                          self.work, sim.delta_hat, sim.tau, sim._held, sim.tv, sim.coupling.current,
                          sim.coupling.external_force, self.gen, self.thr, self.sen, self.cur, self.wnd, self.wav,
                          self.orc, self.gui.args, sim.contacts.block_args(sim.data), xi,
                          self._no_logs if logs is None else logs)
        if self.gui.on:
            self.gui.after()
        self._push()
        return got

    def draw(self, controls: int):
        """The normals of ``controls`` control steps, and the generator's state before them."""
        if not self.per_period:
            return None, _NO_XI
        rewind = self.sim.rng.bit_generator.state
        return rewind, self.sim.rng.standard_normal(controls * self.per_period)

    def used(self, rewind, drawn: int, controls: int) -> None:
        """Only ``controls`` of the ``drawn`` control steps ran: keep only their draws."""
        if rewind is not None and controls < drawn:
            self.sim.rng.bit_generator.state = rewind
            self.sim.rng.standard_normal(controls * self.per_period)

    def step_control(self, t: float) -> dict:
        """Simulation.step_control(t) compiled (the control step at a log instant, no physics);
        in Python for the run's first period (which starts the total variation) or off the table."""
        sim, table = self.sim, self.sim.reference_table
        k = int(round(t / sim.control_dt))
        if sim._tv_first or (table.window(k) is None and not self.gui.on) or abs(k * sim.control_dt - t) >= 1e-9:
            return sim.step_control(t)
        self.call(1, 0, 0, k - table.k0, self.draw(1)[1])
        sim.plant_log_steps = getattr(sim, "plant_log_steps", 0) + 1
        w = self.work
        return {"eta": w[0].copy(), "nu": w[1].copy(), "eta_meas": w[2].copy(), "nu_meas": w[3].copy(),
                "ref": self.gui.table[self.gui.row].copy() if self.gui.on else table.table[k - table.k0]}

    def run(self, k: int, periods: int, recorder) -> None:
        """Periods k .. k + periods - 1 (absolute; the first's control step is done) compiled."""
        sim = self.sim
        done = 0
        while done < periods:
            first = int(done == 0)
            rewind, xi = self.draw(periods - done - first)
            got, why, _ = self.call(periods - done, sim.substeps, first, k + done - sim.reference_table.k0, xi)
            self.used(rewind, periods - done - first, got - first)  # ended on a contact: keep only the draws used
            done += got
            if why == 1:  # the touching pairs changed
                sim.contacts.update(sim.data, recorder)
        sim.plant_periods = getattr(sim, "plant_periods", 0) + periods  # what ran here (tests check the path)


_NO_XI = np.zeros(1)


def reset_plant(sim) -> None:
    """Put back what a run changes outside MuJoCo and the laws: the reference table, the thruster
    drives' shaft speeds, the sensors' buffers and biases, the current's and gusts' Gauss-Markov
    states and the scenario Generator's stream (as they were when the simulation was built), so a
    run after ``reset()`` repeats the first bit for bit. The first call (from ``__init__``) takes
    the snapshot."""
    sim.reference_table.reset()
    fields = [m for m, _ in sim.environment.currents + sim.environment.forces]
    keys = ("_dv", "_db", "_gm")
    snapshot = getattr(sim, "_plant_snapshot", None)
    if snapshot is None:
        sim._plant_snapshot = (sim.rng.bit_generator.state,
                               [{k: getattr(m, k) for k in keys if hasattr(m, k)} for m in fields])
        return
    rng_state, states = snapshot
    sim.rng.bit_generator.state = rng_state
    for model, state in zip(fields, states):
        for key, value in state.items():
            setattr(model, key, value)
    for _, _, drive in sim.thrusters:
        if hasattr(drive, "actuation"):
            drive.actuation.reset()
    for sensor in sim.sensors:
        if sensor is not None:
            sensor.reset(sensor._rng)
