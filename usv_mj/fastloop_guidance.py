"""The observed references in the compiled plant loop: LOS, ILOS and ALOS path guidance
(:class:`usv_mj.los.LOSGuidance`) and the measured formation leader (:class:`usv_mj.formation.
slots.MeasuredLeader` with its :class:`FormationReference` slots).

``Simulation.step_control`` calls every observed reference's ``observe(t, eta, nu, tau_applied,
delta_hat)`` and then samples the references at the same ``t`` (``ReferenceTable.direct``).
:func:`guide` does both in one compiled call per control period, for the block's period ``j``:
it writes the observed vessels' rows of ``table[row + j]``, a scratch table of the block's periods
whose other rows :class:`Guidance` samples beforehand at the block's clock instants (the precomputable
references, sampled at exactly the times the Python loop samples them). Each kernel repeats its
numpy twin operation for operation (the matrix products through numpy's own BLAS routine, as
usv_mj/fastloop_kernels.py; ``y ** 2`` as libm's ``pow`` with a run-time exponent, which numpy's
scalar power calls; the leader filter's ``np.exp`` computed by numpy beforehand), so the rows are
the same bits (tests/test_fastloop_guidance.py).

The clock instants of a block are predicted in numpy (MuJoCo adds the timestep to ``d.time`` each
step); the kernel checks each one against the clock and :meth:`Guidance.after` raises if one
differed. The LOS ``internals`` are views of one persistent array the kernel writes in place.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from usv_mj.fastloop_kernels import NO_TRANS, blas_dgemv
from usv_mj.formation.slots import FormationReference, MeasuredLeader, Slot
from usv_mj.los import LOSGuidance

_I = np.int64
_METHODS = {"los": 0, "ilos": 1, "alos": 2}
_INTERNALS = ("cross_track", "along_track", "los_state")
_WINDOW = 2000  # periods of predicted clock instants (and fixed references' rows) sampled at once


# --- kernels -----------------------------------------------------------------------------------
@numba.njit(cache=True)
def _path_errors(points, angle, seg, x, y):
    """usv_mj.los.path_errors."""
    dx, dy = x - points[seg, 0], y - points[seg, 1]
    c, s = np.cos(angle[seg]), np.sin(angle[seg])
    return dx * c + dy * s, -dx * s + dy * c


@numba.njit(cache=True)
def los_step(t, x, y, method, par, points, angle, length, start, nseg, seg, st, internals, out):
    """LOSGuidance.observe(t, ...) at the position [x, y], then its sample into ``out`` (3, 3).
    ``par``: lookahead, speed, gain, acceptance, 2.0 (the exponent of ``** 2``); ``seg`` (1,) the
    active segment; ``st``: state, t of the last call (NaN: none), psi_d, target x, y;
    ``internals``: cross_track, along_track, los_state."""
    delta, speed, gain, acceptance = par[0], par[1], par[2], par[3]
    k = seg[0]
    x_e, y_e = _path_errors(points, angle, k, x, y)
    while k < nseg - 1 and x_e >= length[k] - acceptance:
        k += 1
        x_e, y_e = _path_errors(points, angle, k, x, y)
    seg[0] = k
    state, t_last = st[0], st[1]
    if t_last == t_last and t > t_last:
        if method == 1:
            rate = delta * y_e / (delta * delta + (y_e + gain * state) ** par[4])
        elif method == 2:
            rate = gain * delta * y_e / np.sqrt(delta * delta + y_e * y_e)
        else:
            rate = 0.0
        state = state + (t - t_last) * rate
    pi_p = angle[k]
    if method == 1:
        psi_d = pi_p - np.arctan((y_e + gain * state) / delta)
    elif method == 2:
        psi_d = pi_p - state - np.arctan(y_e / delta)
    else:
        psi_d = pi_p - np.arctan(y_e / delta)
    st[0], st[1], st[2] = state, t, psi_d
    st[3] = points[k, 0] + x_e * np.cos(pi_p)
    st[4] = points[k, 1] + x_e * np.sin(pi_p)
    internals[0], internals[1], internals[2] = y_e, start[k] + x_e, state
    c, s = np.cos(psi_d), np.sin(psi_d)
    out[0, 0], out[0, 1], out[0, 2] = st[3], st[4], psi_d
    out[1, 0], out[1, 1], out[1, 2] = speed * c, speed * s, 0.0
    out[2, :] = 0.0


@numba.njit(cache=True)
def _rotation(psi, rot):
    """hydrodynamics.rotation(psi) into ``rot`` (3, 3)."""
    c, s = np.cos(psi), np.sin(psi)
    rot[:] = 0.0
    rot[0, 0], rot[0, 1] = c, -s
    rot[1, 0], rot[1, 1] = s, c
    rot[2, 2] = 1.0


@numba.njit(cache=True)
def leader_observe(t, eta_i, nu_i, tau_i, dhat_i, use_model, mass_inv, ex, st, sc, rot, tmp, raw):
    """MeasuredLeader.observe of the leader's rows (tau and delta_hat passed): ``st`` (3, 3) eta,
    eta', the eta'' estimate; ``sc``: t of the last observation, observed (0/1); ``ex`` =
    np.exp(-(t - sc[0]) / T_f), computed by numpy."""
    _rotation(eta_i[2], rot)
    eta_dot = np.empty(3)
    blas_dgemv(NO_TRANS, 3, 3, rot.ctypes.data, 3, nu_i.ctypes.data, eta_dot.ctypes.data)
    dt = t - sc[0]
    observed = sc[1] != 0.0
    if use_model:
        blas_dgemv(NO_TRANS, 3, 3, mass_inv.ctypes.data, 3, tau_i.ctypes.data, tmp.ctypes.data)
        blas_dgemv(NO_TRANS, 3, 3, rot.ctypes.data, 3, tmp.ctypes.data, raw.ctypes.data)
        for a in range(3):
            raw[a] = raw[a] + dhat_i[a]
    elif observed and dt > 0:
        for a in range(3):
            raw[a] = (eta_dot[a] - st[1, a]) / dt
    else:
        raw[:] = st[2]
    if observed and dt > 0:
        for a in range(3):
            st[2, a] = raw[a] + (st[2, a] - raw[a]) * ex
    st[0] = eta_i
    st[1] = eta_dot
    sc[0], sc[1] = t, 1.0


@numba.njit(cache=True)
def formation_rows(t, st, sc, frame, offsets, out):
    """FormationReference.sample(t) of a measured leader (MeasuredLeader.sample) into ``out`` (k, 3, 3)."""
    h = t - sc[0]
    lead = np.empty((3, 3))
    for a in range(3):
        lead[0, a] = st[0, a] + st[1, a] * h + 0.5 * st[2, a] * h * h
        lead[1, a] = st[1, a] + st[2, a] * h
        lead[2, a] = st[2, a]
    for j in range(offsets.shape[0]):
        out[j] = lead
        if frame == 0:
            out[j, 0, 0] = out[j, 0, 0] + offsets[j, 0]
            out[j, 0, 1] = out[j, 0, 1] + offsets[j, 1]
            continue
        psi, r, r_dot = lead[0, 2], lead[1, 2], lead[2, 2]
        c, s = np.cos(psi), np.sin(psi)
        ro0 = c * offsets[j, 0] - s * offsets[j, 1]
        ro1 = s * offsets[j, 0] + c * offsets[j, 1]
        out[j, 0, 0], out[j, 0, 1] = out[j, 0, 0] + ro0, out[j, 0, 1] + ro1
        out[j, 1, 0], out[j, 1, 1] = out[j, 1, 0] + r * -ro1, out[j, 1, 1] + r * ro0
        out[j, 2, 0] = out[j, 2, 0] + (r_dot * -ro1 - (r * r) * ro0)
        out[j, 2, 1] = out[j, 2, 1] + (r_dot * ro0 - (r * r) * ro1)


@numba.njit(cache=True)
def guide(t, j, eta, nu, tau_applied, delta_hat, table, row, gui):
    """Every observed reference's observe(t, ...) and sample(t), for the block's period ``j``,
    into ``table[row + j]`` (``gui`` as :meth:`Guidance.args` packs it; off: nothing)."""
    on, times, flag, los, fm = gui
    if not on:
        return
    if t != times[row + j]:
        flag[0] = 1
    rows = table[row + j]
    index, method, par, points, angle, length, start, nseg, seg, st, internals = los
    for q in range(index.shape[0]):
        i = index[q]
        los_step(t, eta[i, 0], eta[i, 1], method[q], par[q], points[q], angle[q], length[q], start[q], nseg[q],
                 seg[q:q + 1], st[q], internals[q], rows[i])
    f_on, leader, use_model, mass_inv, fst, fsc, ex, frame, offsets, followers, rot, tmp, raw, out = fm
    if f_on:
        leader_observe(t, eta[leader], nu[leader], tau_applied[leader], delta_hat[leader], use_model, mass_inv,
                       ex[row + j], fst, fsc, rot, tmp, raw)
        formation_rows(t, fst, fsc, frame, offsets, out)
        for s in range(followers.shape[0]):
            rows[followers[s]] = out[s]


# --- packing -----------------------------------------------------------------------------------
def _fixed(ref, depth=0) -> bool:
    """``ref`` (and any reference it wraps) samples without observing the fleet: the block may sample
    it beforehand (a slot following an LOS-guided leader, say, may not)."""
    observes = hasattr(ref, "observe") and type(ref) is not FormationReference  # (its observe: the leader's)
    if depth > 4 or observes or not getattr(ref, "precomputable", True):
        return False
    inner = [v for v in vars(ref).values() if hasattr(v, "sample")] if hasattr(ref, "__dict__") else []
    return all(_fixed(v, depth + 1) for v in inner)


def _z(*shape, dtype=float):
    return np.zeros(shape, dtype)


class Guidance:
    """A Simulation's observed references packed for :func:`guide`; ``covered`` False when it has
    one the kernels do not cover (then the Python loop runs), ``on`` False when it has none."""

    def __init__(self, sim):
        self.sim, self.covered, self.flag = sim, True, np.zeros(1, _I)
        los, slots, self.fixed = [], [], []
        for ref, index in sim.references:
            if type(ref) is LOSGuidance and len(index) == 1 and ref.index == index[0]:
                los.append(ref)
            elif isinstance(ref, Slot) and type(ref.formation.leader) is MeasuredLeader:
                slots.append((ref, index))
                self.covered &= type(ref.formation) is FormationReference
            else:
                self.fixed.append((ref, index))
                self.covered &= _fixed(ref)
        self.los = los
        self.on = bool(los or slots)
        self.los_args = self._pack_los(los)
        self.formation = self._pack_formation(slots)
        self.args = (False, _z(1), self.flag, self.los_args, self.formation[1])
        self._exp_cache: dict[float, float] = {}

    def _pack_los(self, los):
        m, kmax = len(los), max([len(g.path.points) for g in los], default=2)
        points, angle, length, start = _z(m, kmax, 2), _z(m, kmax - 1), _z(m, kmax - 1), _z(m, kmax)
        for q, g in enumerate(los):
            k = len(g.path.points)
            points[q, :k], angle[q, :k - 1], length[q, :k - 1], start[q, :k] = (g.path.points, g.path.angle,
                                                                                 g.path.length, g.path.start)
        self.internals = _z(m, 3)
        for q, g in enumerate(los):  # the objects' internals become views of one array the kernel writes
            self.covered &= set(g.internals) == set(_INTERNALS)
            if self.covered:
                for c, key in enumerate(_INTERNALS):
                    self.internals[q, c] = g.internals[key][0]
                g.internals = {key: self.internals[q, _INTERNALS.index(key):_INTERNALS.index(key) + 1]
                               for key in g.internals}
        par = np.array([[g.lookahead, g.speed, g.gain, g.acceptance, 2.0] for g in los]).reshape(m, 5)
        return (np.array([g.index for g in los], _I), np.array([_METHODS[g.method] for g in los], _I), par,
                points, angle, length, start, np.array([len(g.path.length) for g in los], _I), _z(m, dtype=_I),
                _z(m, 5), self.internals)

    def _pack_formation(self, slots):
        formations = {id(s.formation): s.formation for s, _ in slots}
        self.covered &= len(formations) <= 1
        if not slots or not self.covered:
            return None, (False, 0, False, _z(3, 3), _z(3, 3), _z(2), _z(1), 0, _z(0, 2), _z(0, dtype=_I),
                          _z(3, 3), _z(3), _z(3), _z(0, 3, 3))
        formation = slots[0][0].formation
        leader, k = formation.leader, len(formation)
        followers = np.full(k, -1, _I)
        for s, index in slots:
            followers[s.j] = index[0]
        self.covered &= bool(np.all(followers >= 0)) and len(slots) == k and all(len(i) == 1 for _, i in slots)
        mass_inv = _z(3, 3) if leader.mass_inv is None else np.ascontiguousarray(leader.mass_inv, dtype=float)
        return formation, (True, leader.index, leader.mass_inv is not None, mass_inv, _z(3, 3), _z(2), _z(1),
                           0 if formation.frame == "world" else 1, np.ascontiguousarray(formation.offsets), followers,
                           _z(3, 3), _z(3), _z(3), _z(k, 3, 3))

    # --- one block ------------------------------------------------------------------------------
    def before(self, periods: int, first: bool, substeps: int):
        """Pull the objects' state; return the table the block reads (rows: periods, the fixed
        references sampled at their clock instants) and the row of its first period."""
        row = self._window(periods)
        _, _, _, _, _, _, _, _, seg, st, _ = self.los_args
        for q, g in enumerate(self.los):
            seg[q] = g.segment
            st[q] = g.state, np.nan if g.t is None else g.t, g.psi_d, g.target[0], g.target[1]
        formation, fm = self.formation
        if formation is not None:
            fm = self._pull_leader(formation.leader, fm, row, periods, first)
        self.flag[0] = 0
        self.args = (True, self.times, self.flag, self.los_args, fm)
        self.row = row
        return self.table, row

    def _window(self, periods: int) -> int:
        """The row of the present clock instant in the window of predicted instants (MuJoCo adds
        the timestep to d.time at each step), refilled from it when it does not hold the block."""
        sim, t = self.sim, self.sim.data.time
        times = getattr(self, "times", None)
        row = int(np.searchsorted(times, t)) if times is not None else 0
        if times is None or row + periods > len(times) or times[row] != t:
            count, substeps = max(_WINDOW, periods), sim.substeps
            steps = np.full((count - 1) * substeps + 1, sim.model.opt.timestep)
            steps[0] = t
            self.times = times = np.add.accumulate(steps)[::substeps]
            self.table = np.zeros((count, sim.n, 3, 3))
            for ref, index in self.fixed:
                self.table[:, index] = np.asarray(ref.sample(times)).reshape(count, -1, 3, 3)
            self.exps, row = np.ones(count), 0
        return row

    def _pull_leader(self, leader, fm, row, periods, first):
        """The leader's state into the kernel's arrays, and np.exp(-dt / T_f) of each period's dt."""
        fst, fsc, ex = fm[4], fm[5], self.exps
        fst[0], fst[1], fst[2] = leader.eta, leader.eta_dot, leader.eta_ddot
        fsc[:] = leader.t, float(leader._observed)
        fm = fm[:6] + (ex,) + fm[7:]
        self.formation = self.formation[0], fm
        j0 = row + (1 if first else 0)
        if j0 >= row + periods:
            return fm
        times = self.times[j0:row + periods]
        prev = np.concatenate([[leader.t], times[:-1]])
        cache = self._exp_cache
        for j, a in enumerate((-(times - prev) / leader.filter_time).tolist()):  # observe's -dt / T_f
            if a not in cache:
                cache[a] = np.exp(a)  # numpy's exp of a float, as the Python loop calls it
            ex[j0 + j] = cache[a]
        return fm

    def after(self) -> None:
        """Push the kernels' state back into the objects."""
        if self.flag[0]:
            raise RuntimeError("fastloop_guidance: the clock differed from the block's predicted instants")
        _, _, _, _, _, _, _, _, seg, st, _ = self.los_args
        for q, g in enumerate(self.los):
            g.segment, g.state, g.psi_d = int(seg[q]), float(st[q, 0]), float(st[q, 2])
            g.t = None if math.isnan(st[q, 1]) else float(st[q, 1])
            g.target = st[q, 3:5].copy()
        formation, fm = self.formation
        if formation is not None:
            leader, fst, fsc = formation.leader, fm[4], fm[5]
            leader.eta, leader.eta_dot, leader.eta_ddot = fst[0].copy(), fst[1].copy(), fst[2].copy()
            leader.t, leader._observed = float(fsc[0]), bool(fsc[1])
            formation._cache_t = None
