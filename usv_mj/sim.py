"""The one simulation loop, over what :func:`usv_mj.compose.compose` built. Per control period
(zero-order hold): measure, sample the references, update observers and controllers (once per
group of vessels sharing specs), write the actuators, step MuJoCo (RK4 by default; the
hydrodynamics run in MuJoCo's passive callback at every stage, usv_mj/coupling.py).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import mujoco
import numpy as np

from usv_mj.compose import Overrides, compose
from usv_mj.fastloop import accumulate_tv as _accumulate_tv, control_block
from usv_mj.fastloop_plan import plant_loop, reset_plant
from usv_mj.fastloop_records import Records, capacity, run_records
from usv_mj.monitors import NUMERIC_LIMIT, ContactMonitor, EnvelopeMonitor, SimulationStopped  # noqa: F401 (re-exported)
from usv_mj.reference_table import ReferenceTable
from usv_mj.scenario import Scenario


class SimulationDiverged(SimulationStopped):
    """The state became non-finite or numerically exploded (|q| or |q'| > ``NUMERIC_LIMIT``, or
    MuJoCo's bad-state warnings); a fast but finite state is not a divergence."""

    verb = "diverged"


@dataclass
class History:
    """Everything logged, at the log rate: ``t`` (T,), fields (T, n, k) (kept as chunks of instants)."""

    t: list = field(default_factory=list)
    fields: dict = field(default_factory=dict)

    def append(self, t: float, state: dict[str, np.ndarray]) -> None:
        self.t.append(t)
        for key, value in state.items():
            self.fields.setdefault(key, []).append(np.array(value, dtype=float)[None])

    def extend(self, t: np.ndarray, fields: dict[str, np.ndarray]) -> None:
        """Many instants at once: ``t`` (m,), fields (m, n, k) (kept, not copied)."""
        self.t.extend(t.tolist())
        for key, value in fields.items():
            self.fields.setdefault(key, []).append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {"t": np.asarray(self.t)}
        out.update({k: np.concatenate(v) for k, v in self.fields.items()})
        return out


class Simulation:
    """Steps and runs what :func:`usv_mj.compose.compose` built from a scenario."""

    def __init__(self, scenario: Scenario, *, seed: int | None = None, compiled: bool = True,
                 overrides: Overrides | None = None):
        """``overrides`` (:class:`usv_mj.compose.Overrides`) change the run without editing the
        scenario; ``seed`` is a shorthand for ``Overrides(seed=...)``. ``compiled=False`` keeps
        every control period in Python (the reference the compiled inner loop is tested against,
        bit for bit)."""
        overrides = overrides or Overrides()
        if seed is not None:
            overrides = dataclasses.replace(overrides, seed=seed)
        parts = compose(scenario, overrides)
        self.scenario, self.seed, self.rng = scenario, parts.seed, parts.rng
        self.allow_compiled = compiled
        self.plant = plant = parts.plant
        self.model, self.data, self.coupling = plant.model, plant.data, plant.coupling
        self.names, self.n, self.hulls = plant.names, plant.n, plant.hulls
        timing = parts.timing
        self.timestep, self.control_dt = timing.timestep, timing.control_dt
        self.substeps, self.log_every = timing.substeps, timing.log_every
        self.actuator_ids, self.bmat = plant.actuator_ids, plant.bmat
        self.references, self.environment, self.groups = parts.references, parts.environment, parts.groups
        self.formation = parts.formation
        self.generalized, self.generalized_limits = parts.generalized, parts.generalized_limits
        self.thrusters, self.sensors = parts.thrusters, parts.sensors
        self._observed_refs = [r for r, _ in self.references if hasattr(r, "observe")]
        self._observed_refs_internals = [(r, i) for r, i in self.references if hasattr(r, "internals")]
        self.reference_table = ReferenceTable(self.references, self.n, self.control_dt)
        self._needs_truth = any(hasattr(g.observer, "set_truth") for g in self.groups)
        self._single_group = len(self.groups) == 1 and getattr(self.groups[0].controller, "commands", "tau") == "tau"
        self._generalized_ctrl = self.actuator_ids[self.generalized].ravel()
        self._has_sensors = any(s is not None for s in self.sensors)
        self._has_fields = bool(self.environment.currents or self.environment.forces)
        # Nothing changes the actuators between logs: step a whole log period per Python call.
        self.static = (all(g.controller.name == "open_loop" and g.observer.name == "none" for g in self.groups)
                       and not self.thrusters and not self._has_sensors and not self._has_fields
                       and self.generalized_limits is None)
        self.reset()

    def reset(self) -> None:
        reset_plant(self)  # the reference table, thruster drives, sensors, fields and the seed's stream
        d = self.data
        mujoco.mj_resetData(self.model, d)
        self.plant.reset(self.scenario.vessels)
        mujoco.mj_forward(self.model, d)
        self.tau = np.zeros((self.n, 3))
        self.delta_hat = np.zeros((self.n, 3))
        eta, nu = self.state()
        ref = self.reference_table.sample(0.0)
        for g in self.groups:
            g.observer.reset(0.0, eta[g.index], nu[g.index])
            g.controller.reset(0.0, eta[g.index], nu[g.index], ref[g.index])
        self.contacts = ContactMonitor(self.model)
        self.envelope = EnvelopeMonitor(self.names, [v.definition.envelope for v in self.scenario.vessels],
                                        self.scenario.simulation.max_speed)
        # Total variation at the control rate (fastloop.accumulate_tv): applied, commanded, previous.
        self.tv, self._held, self._tv_first = np.zeros((4, self.n, 3)), np.zeros((self.n, 3)), True

    # --- per step -------------------------------------------------------------------------
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(eta, nu), each (n, 3): eta from qpos, nu = R(psi)^T qvel."""
        eta, nu = np.empty((self.n, 3)), np.empty((self.n, 3))
        self.plant.state(eta, nu)
        return eta, nu

    def applied_tau(self) -> np.ndarray:
        """The body-frame generalized force the actuators apply now, tau = B ctrl, (n, 3) (6-DOF
        vessels: the thrust of their shaft speeds, :class:`usv_mj.plant.Plant`)."""
        out = np.empty((self.n, 3))
        self.plant.applied_tau(out)
        return out

    def lumped_disturbance(self, tau: np.ndarray | None = None) -> np.ndarray:
        """The true Delta = eta'' - R M^-1 tau (units of eta''), from MuJoCo's exact qacc;
        ``tau`` is :meth:`applied_tau`, passed in when the caller has it already."""
        mujoco.mj_forward(self.model, self.data)
        out = np.empty((self.n, 3))
        self.plant.lumped_disturbance(self.applied_tau() if tau is None else tau, out)
        return out

    def step_control(self, t: float) -> dict[str, np.ndarray]:
        """One control period: measure, estimate, control, actuate, integrate."""
        eta_true, nu_true = self.state()
        eta, nu = self.measure(t, eta_true, nu_true)
        tau_applied = self.applied_tau()
        for r in self._observed_refs:  # formations built from the leader's measured state
            r.observe(t, eta, nu, tau_applied, self.delta_hat)
        ref = self.reference_table.sample(t)
        truth = self.lumped_disturbance() if self._needs_truth else None
        if self._single_group:  # the whole fleet in one group: no gather/scatter copies
            g = self.groups[0]
            if truth is not None and hasattr(g.observer, "set_truth"):
                g.observer.set_truth(truth)
            self.delta_hat[:] = g.observer.update(t, eta, nu, tau_applied)
            self.tau[:] = g.controller.compute(t, eta, nu, ref, self.delta_hat)
        else:
            for g in self.groups:
                i = g.index
                if truth is not None and hasattr(g.observer, "set_truth"):
                    g.observer.set_truth(truth[i])
                self.delta_hat[i] = g.observer.update(t, eta[i], nu[i], tau_applied[i])
                out = g.controller.compute(t, eta[i], nu[i], ref[i], self.delta_hat[i])
                self.tau[i] = out if getattr(g.controller, "commands", "tau") == "tau" else self._command(i, out)
        ctrl = self.data.ctrl
        tau = self.tau[self.generalized]
        if self.generalized_limits is not None:
            tau = np.clip(tau, -self.generalized_limits, self.generalized_limits)
        ctrl[self._generalized_ctrl] = tau.ravel()
        for k, ids, drive in self.thrusters:
            ctrl[ids] = drive(self.tau[k], self.control_dt)
        self.plant.held_tau(ctrl, self._held)
        _accumulate_tv(self.tv, self._held, self.tau, self._tv_first)
        self._tv_first = False
        if self._has_fields:
            self.plant.update_environment(self.environment, t, self.control_dt, eta_true, nu_true)
        return {"eta": eta_true, "nu": nu_true, "eta_meas": eta, "nu_meas": nu, "ref": ref}

    def measure(self, t, eta, nu):
        if not self._has_sensors:
            return eta, nu
        eta, nu = eta.copy(), nu.copy()
        for i, sensor in enumerate(self.sensors):
            if sensor is not None:
                e, v = sensor.measure(t, eta[i:i + 1], nu[i:i + 1])
                eta[i], nu[i] = e[0], v[0]
        return eta, nu

    def _command(self, index, commands) -> np.ndarray:
        """Write actuator commands (a ``commands = "actuators"`` controller) of vessels ``index`` to
        ctrl; return the tau they hold (what ``tau_cmd`` logs)."""
        for i, row in zip(index, commands):
            self.data.ctrl[self.plant.vessel_actuators[i]] = row
        held = np.empty((self.n, 3))
        self.plant.held_tau(self.data.ctrl, held)
        return held[index]

    def log_record(self, t: float, snapshot: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        tau = self.applied_tau()
        record = {"eta": snapshot["eta"], "nu": snapshot["nu"], "tau": tau,
                  "tau_cmd": self.tau.copy(), "eta_d": snapshot["ref"][:, 0], "eta_d_dot": snapshot["ref"][:, 1],
                  "delta": self.lumped_disturbance(tau), "delta_hat": self.delta_hat.copy(),
                  "ctrl": self.plant.ctrl()}
        full = self.plant.state6()  # 6-DOF vessels: the full state (recording/recorder.py logs it as eta, nu)
        if full is not None:
            record["eta6"], record["nu6"] = full
        if self._has_sensors:
            record["eta_meas"], record["nu_meas"] = snapshot["eta_meas"], snapshot["nu_meas"]
        for g in self.groups:
            for owner in (g.controller, g.observer):
                for key, value in getattr(owner, "internals", {}).items():
                    value = np.asarray(value, dtype=float).reshape(len(g.index), -1)
                    record.setdefault(key, np.full((self.n, value.shape[1]), np.nan))[g.index] = value
        for reference, index in self._observed_refs_internals:  # guidance signals (LOS errors)
            for key, value in reference.internals.items():
                value = np.asarray(value, dtype=float).reshape(len(index), -1)
                record.setdefault(key, np.full((self.n, value.shape[1]), np.nan))[index] = value
        return record

    def log_instant(self, t: float, snapshot, history: History, recorder, progress, duration) -> None:
        """What the loop does at a log instant after the control step: check the state, record,
        watch the envelope, keep and log the record."""
        self._check_state(t)
        record = self.log_record(t, snapshot)
        self.envelope.update(t, snapshot["nu"], record["tau"])
        history.append(t, record)
        if recorder is not None:
            recorder.write_state(t, record)
        if progress is not None:
            progress(t, duration)

    def run(self, duration: float | None = None, *, recorder=None, progress=None,
            records_per_call: int | None = None) -> "RunResult":
        """Run to ``duration`` (default: the scenario's); log to ``recorder`` as it goes.
        ``records_per_call``: at most this many log periods per compiled call (a live run takes
        1, so that its records leave as they are made; default: usv_mj/fastloop_records.py's)."""
        duration = self.scenario.simulation.duration if duration is None else duration
        n_control = int(round(duration / self.control_dt))
        history = History()
        stopped = None
        compiled = self._compiled_block()
        try:
            records = getattr(compiled, "records_type", Records)(self, capacity(self)) if hasattr(compiled, "call") else None  # otter6: 6-DOF loops bring Records6
            if records is not None and records.carried:  # the compiled block writes the records too
                run_records(self, compiled, records, n_control, history, recorder, progress, duration,
                            records_per_call)
            else:
                self._run_loop(compiled, n_control, history, recorder, progress, duration)
        except SimulationStopped as exc:
            stopped = exc
        return RunResult(self, history.arrays(), stopped if isinstance(stopped, SimulationDiverged) else None,
                         stopped if not isinstance(stopped, SimulationDiverged) else None,
                         self.tv[:2].copy(), list(self.envelope.excursions))

    def _run_loop(self, compiled, n_control, history, recorder, progress, duration) -> None:
        """The loop with every log instant in Python (the reference of usv_mj/fastloop_records.py)."""
        m, d = self.model, self.data
        # Python runs every control period, or (open loop; compiled laws) only the log instants.
        stride = self.log_every if (self.static or compiled) else 1
        block = self.log_every * max(1, 2000 // self.log_every)
        table = self.reference_table
        k_done = int(round(d.time / self.control_dt))
        for k in range(0, n_control + 1, stride):
            t = d.time
            if table.precomputable and k % block == 0:
                table.fill(k_done + k, min(block, n_control + 1 - k))
            snapshot = (compiled.step_control if hasattr(compiled, "step_control") else self.step_control)(t)
            if k % self.log_every == 0:
                self.log_instant(t, snapshot, history, recorder, progress, duration)
            if k >= n_control:
                break
            periods = min(stride, n_control - k)
            if compiled:
                self._run_compiled(compiled, k_done + k, periods, recorder)
                continue
            mujoco.mj_step(m, d, nstep=periods * self.substeps)
            if d.ncon or self.contacts.touching:
                self.contacts.update(d, recorder)

    def _compiled_block(self):
        """The compiled plant loop (usv_mj/fastloop_plan.py), else the kernels for the compiled inner
        loop of usv_mj/fastloop.py, or None if neither applies."""
        from usv_mj.fastloop_plan6 import plant_loop6  # noqa: PLC0415 (otter6: 6-DOF fleets; lazy, off the CLI's start)
        loop = plant_loop(self) if self.plant.planar_only else plant_loop6(self)  # otter6
        if loop is not None:
            return loop
        if (not self.allow_compiled or len(self.groups) != 1 or not self.plant.planar_only or self.thrusters
                or self._has_sensors or self._has_fields
                or self.generalized_limits is not None
                or self._needs_truth or self._observed_refs or self.static
                or not self.reference_table.precomputable):
            return None
        g = self.groups[0]
        if not (hasattr(g.observer, "kernel_spec") and hasattr(g.controller, "kernel_spec")):
            return None
        return g.observer.kernel_spec(), g.controller.kernel_spec()

    def _run_compiled(self, kernels, k, periods, recorder) -> None:
        """Periods k .. k + periods - 1 (absolute indices; the first's control step is done) in
        compiled code."""
        if hasattr(kernels, "run"):  # a fastloop_plan.PlantLoop
            return kernels.run(k, periods, recorder)
        (obs_kernel, obs_state), (ctl_kernel, ctl_state) = kernels
        if not hasattr(self, "_scratch"):
            self._scratch = tuple(np.zeros((self.n, 3)) for _ in range(3))
            self._ctrl_index = np.ascontiguousarray(self.actuator_ids, dtype=np.int64)
        eta, nu, tau_applied = self._scratch
        done = 0
        while done < periods:
            done += control_block(self.model._address, self.data._address, periods - done, self.substeps,
                                  done == 0, self.control_dt, self.coupling.dof, self.bmat, self._ctrl_index,
                                  self.reference_table.table, k + done - self.reference_table.k0, obs_kernel, obs_state,
                                  ctl_kernel, ctl_state, eta, nu, tau_applied, self.delta_hat, self.tau,
                                  self._held, self.tv, self.contacts.block_args(self.data))
            if self.data.ncon or self.contacts.touching:
                self.contacts.update(self.data, recorder)

    _BAD = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)

    def _check_state(self, t) -> None:
        """Raise SimulationDiverged on MuJoCo's bad-state warnings (it resets such a state and
        carries on; the warning's dof names the vessel) or a non-finite or exploded q, q'."""
        d = self.data
        number = d.warning.number  # one array of the counts (each .number builds one)
        bad = [w for w in self._BAD if number[int(w)]]
        if bad:
            dof = int(d.warning[int(bad[0])].lastinfo)
            owner = self.plant.vessel_of_dof(dof)
            raise SimulationDiverged(t, f"MuJoCo reported {', '.join(b.name for b in bad)} (dof {dof})",
                                     None if owner is None else self.names[owner])
        exploded = self.plant.exploded(NUMERIC_LIMIT)
        if exploded is not None:
            i, q, v = exploded
            raise SimulationDiverged(t, f"q = {q.tolist()}, q' = {v.tolist()}: non-finite or beyond "
                                        f"{NUMERIC_LIMIT:g}", self.names[i])


@dataclass
class RunResult:
    """A run's logged ``arrays``, why it ended early (``diverged``: numerics; ``stopped``: the
    scenario's max_speed), the total variation of tau at the control rate ``total_variation``
    (2, n, 3): [0] applied, [1] commanded) and the envelope excursions (:class:`EnvelopeMonitor`)."""

    simulation: Simulation
    arrays: dict[str, np.ndarray]
    diverged: SimulationDiverged | None = None
    stopped: SimulationStopped | None = None
    total_variation: np.ndarray | None = None
    envelope_excursions: list = field(default_factory=list)

    @property
    def status(self) -> str:
        return "diverged" if self.diverged else "stopped" if self.stopped else "ok"

    def vessel(self, name: str) -> dict[str, np.ndarray]:
        i = self.simulation.names.index(name)
        return {k: (v if k == "t" else v[:, i]) for k, v in self.arrays.items()}
