"""Log records written by the compiled plant block itself, many log instants per call.

:func:`usv_mj.fastloop_plant.plant_block` records at every log instant what
``Simulation.log_record`` records (the true and measured state, the applied and commanded tau,
the true Delta through ``mj_forward``, Delta_hat, ctrl and every law's and guidance's
``internals``, copied from their arrays' addresses) into the preallocated :class:`Records`, and
checks what the Python loop checks at that instant (``Simulation._check_state``, the envelope's
``max_speed``, the run's non-finite records), stopping there. :func:`run_records` is
``Simulation.run``'s loop around it: one call per up to :data:`CAPACITY` log instants, then the
block's records go to the envelope, the history and the recorder at once
(``write_block``). The run, its records and its log are bit for bit the Python loop's
(``tests/test_fastloop_records.py``); the Python loop stays the reference.
"""
from __future__ import annotations

import functools
import math

import mujoco
import numpy as np

from usv_mj import mujoco_messages
from usv_mj.monitors import NUMERIC_LIMIT

CAPACITY = 400  # log instants per compiled call (4 s at 100 Hz): the per-call Python, amortized (50: +10 % run time)
HULL_STEPS = 40_000  # at most this many hull-steps per call (~0.25 s of wall time): a killed run loses little
_I = np.int64


def capacity(sim) -> int:
    """The records one call can fill: :data:`CAPACITY`, or fewer where :data:`HULL_STEPS` ends it first."""
    return max(2, min(CAPACITY, HULL_STEPS // (sim.log_every * sim.substeps * sim.n) + 1))


class NotCarried(Exception):
    """A law's or a guidance's ``internals`` value the records cannot copy by address."""


class Records:
    """``capacity`` log instants of one simulation: times, table rows, the (8, n, 3) core fields
    (eta, nu, tau, tau_cmd, Delta, Delta_hat, measured eta, nu), ctrl (n, ka) and the internals' memory, and how to turn them into records."""

    def __init__(self, sim, capacity: int):
        n, ka = sim.n, sim.actuator_ids.shape[1]
        self.sim, self.capacity, self.limit = sim, capacity, NUMERIC_LIMIT
        self.times, self.rows = np.zeros(capacity), np.zeros(capacity, _I)
        self.core, self.ctrl = np.zeros((capacity, 8, n, 3)), np.zeros((capacity, n, ka))
        self.mass_inv = np.ascontiguousarray(sim.plant.mass_inv, dtype=float)
        max_speed = sim.scenario.simulation.max_speed
        self.max_speed = math.inf if max_speed is None else float(max_speed)
        self.warn = sim.data.warning.number.ctypes.data + 8 * int(mujoco.mjtWarning.mjWARN_BADQPOS)
        self._bound, self.internals = None, np.zeros((capacity, 0))
        self._addr = self._length = self._offset = np.zeros(0, _I)
        try:
            self.bind()
            self.carried = True
        except NotCarried:
            self.carried = False

    # --- the internals, by address ------------------------------------------------------------
    def _sources(self) -> list[tuple[str, np.ndarray, object]]:
        """(key, vessel rows, value) of every internal, in ``Simulation.log_record``'s order."""
        sim, out = self.sim, []
        for g in sim.groups:
            for owner in (g.controller, g.observer):
                out += [(key, np.asarray(g.index), value) for key, value in getattr(owner, "internals", {}).items()]
        for reference, index in sim._observed_refs_internals:
            out += [(key, np.asarray(index), value) for key, value in reference.internals.items()]
        return out

    def bind(self) -> None:
        """(Re)read where the internals live; call before every block (a law may rebind them)."""
        sources = self._sources()
        if self._bound is not None and len(sources) == len(self._bound) and all(
                v is b[2] and v.ctypes.data == b[3] for (_, _, v), b in zip(sources, self._bound)):
            return
        bound, addr, length, offset, total = [], [], [], [], 0
        for key, index, value in sources:
            if not (isinstance(value, np.ndarray) and value.dtype == np.float64 and value.size
                    and all(s % 8 == 0 for s in value.strides)):
                raise NotCarried(key)
            low, high = np.lib.array_utils.byte_bounds(value)
            words = (high - low) // 8
            bound.append((key, index, value, value.ctypes.data, total + (value.ctypes.data - low) // 8))
            addr.append(low), length.append(words), offset.append(total)
            total += words
        self._bound = bound
        self._addr, self._length, self._offset = (np.array(a, _I) for a in (addr, length, offset))
        self.internals = np.zeros((self.capacity, total))

    def logs(self, phase: int, every: int) -> tuple:
        """plant_block's ``logs`` argument: record at the periods j with (phase + j) % every == 0."""
        rec = (self.times, self.rows, self.core, self.ctrl, self._addr, self._length, self._offset, self.internals,
               self.mass_inv, self.max_speed)
        return int(phase), int(every), int(self.warn), float(self.limit), rec

    # --- the records of one call --------------------------------------------------------------
    def block(self, m: int, table: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The first ``m`` records: times (m,) and ``Simulation.log_record``'s fields, each (m, n, k);
        ``table`` the reference table the call read (its rows hold eta_d, eta_d')."""
        sim, core = self.sim, self.core[:m]
        ref = table[self.rows[:m]]
        out = {"eta": core[:, 0].copy(), "nu": core[:, 1].copy(), "tau": core[:, 2].copy(),
               "tau_cmd": core[:, 3].copy(), "eta_d": ref[:, :, 0], "eta_d_dot": ref[:, :, 1],
               "delta": core[:, 4].copy(), "delta_hat": core[:, 5].copy(), "ctrl": self.ctrl[:m].copy()}
        if sim._has_sensors:
            out["eta_meas"], out["nu_meas"] = core[:, 6].copy(), core[:, 7].copy()
        rows, step = self.internals[:m], self.internals.strides[0]
        for key, index, value, _, start in self._bound:
            view = np.lib.stride_tricks.as_strided(rows[:, start:], (m,) + value.shape, (step,) + value.strides)
            value = np.array(view).reshape(m, len(index), -1)
            out.setdefault(key, np.full((m, sim.n, value.shape[2]), np.nan))[:, index] = value
        return self.times[:m].copy(), out


def write_block(sink, t: np.ndarray, fields: dict[str, np.ndarray]) -> None:
    """``sink.write_block(t, fields)``, or one ``write_state`` per instant if it has none."""
    method = getattr(sink, "write_block", None)
    if method is not None:
        return method(t, fields)
    for r in range(len(t)):
        sink.write_state(float(t[r]), {k: v[r] for k, v in fields.items()})


def _emit(sim, loop, records, m, why, history, recorder, progress, duration) -> None:
    """A call's records, as the Python loop takes each: envelope, history, recorder, progress."""
    if not m:
        return
    t, fields = records.block(m, loop.table)
    last = m - 1 if why == 3 else m  # 3: the last record's speed stops the run in the envelope
    if last:
        part = fields if last == m else {k: v[:last] for k, v in fields.items()}
        sim.envelope.update_block(t[:last], part["nu"], part["tau"])
        history.extend(t[:last], part)
        if recorder is not None:
            write_block(recorder, t[:last], part)
        for r in range(last if progress is not None else 0):  # at every record, as the Python loop
            progress(float(t[r]), duration)
    if why == 3:
        row = {k: v[-1] for k, v in fields.items()}
        sim.envelope.update(float(t[-1]), row["nu"], row["tau"])  # raises SimulationStopped
        history.append(float(t[-1]), row)
        if recorder is not None:
            recorder.write_state(float(t[-1]), row)
        if progress is not None:
            progress(float(t[-1]), duration)


def run_records(sim, loop, records: Records, n_control: int, history, recorder, progress, duration: float,
                per_call: int | None = None) -> None:
    """``Simulation.run``'s loop for a :class:`usv_mj.fastloop_plan.PlantLoop`: the first log
    instant in Python (it starts the total variation), then calls of ``per_call`` log periods
    into ``records`` (``Records(sim, capacity(sim))``, :attr:`Records.carried`)
    (at most its capacity - 1, the default, and :data:`HULL_STEPS` hull-steps), each ending early on
    a reference window's end, a contact or a check, as the Python loop would. A MuJoCo fatal error
    inside a call (usv_mj/mujoco_messages.py) first hands the call's complete records to ``recorder``."""
    with mujoco_messages.on_fatal(functools.partial(_rescue, records, loop, recorder)):
        _run_records(sim, loop, records, n_control, history, recorder, progress, duration, per_call)


def _rescue(records: Records, loop, recorder, message: str) -> None:
    """The records of the call MuJoCo failed in, for the log: the rows written (their times were
    NaN before the call), less the last, which may be the one whose true Delta (``mj_forward``) failed."""
    m = int(np.count_nonzero(~np.isnan(records.times))) - 1
    if m > 0 and recorder is not None:
        write_block(recorder, *records.block(m, loop.table))


def _run_records(sim, loop, records: Records, n_control: int, history, recorder, progress, duration: float,
                 per_call: int | None) -> None:
    table, every, dt = sim.reference_table, sim.log_every, sim.control_dt
    most = records.capacity - 1 if per_call is None else min(per_call, records.capacity - 1)
    window = every * max(1, 2000 // every, most)  # reference rows sampled at once: a call's worth
    k_done = int(round(sim.data.time / dt))
    cap = HULL_STEPS // (every * sim.substeps * sim.n)  # log periods per call
    k, skip = 0, 0
    while True:
        if table.precomputable and table.window(k_done + k) is None:
            table.fill(k_done + k, min(window, n_control + 1 - k))
        if (k == 0 or k >= n_control) and skip == 0 and k % every == 0:  # the run's first or last instant
            t = sim.data.time
            sim.log_instant(t, loop.step_control(t), history, recorder, progress, duration)
            skip = 2
        if k >= n_control:
            return
        periods = min(n_control - k, every * max(1, min(most, cap)))
        if table.precomputable:  # else the observed references' own window (usv_mj/fastloop_guidance.py)
            periods = min(periods, table.k0 + len(table.table) - k_done - k)
        records.bind()
        records.times[:] = np.nan  # the rows this call writes (_rescue)
        first = int(skip >= 1)
        rewind, xi = loop.draw(periods - first)
        done, why, m = loop.call(periods, sim.substeps, skip, k_done + k - table.k0, xi,
                                 records.logs(k % every, every))
        loop.used(rewind, periods - first, done + (why >= 2) - first)
        _emit(sim, loop, records, m, why, history, recorder, progress, duration)
        k += done
        sim.plant_periods = getattr(sim, "plant_periods", 0) + done  # what ran compiled (tests check the path)
        sim.plant_records = getattr(sim, "plant_records", 0) + m
        skip = 0 if why <= 1 else 1 if why == 2 else 2
        if why == 1:
            sim.contacts.update(sim.data, recorder)
        elif why == 2:
            sim._check_state(sim.data.time)  # raises SimulationDiverged, naming the vessel
