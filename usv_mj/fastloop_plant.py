"""The compiled inner loop with the real plant: thrusters, sensors, current, wind and waves.

:func:`plant_block` is :func:`usv_mj.fastloop.control_block` with everything ``Simulation.
step_control`` does per control period for one group of vessels: measure (usv_mj/sensors.py),
estimate and control (the laws' kernels), actuate (generalized forces, clipped to their limits, or
thrust allocation and propeller dynamics, usv_mj/actuation.py), then refresh the current and the
held wind and wave forces (usv_mj/environment/), through the numba twins of
usv_mj/fastloop_kernels.py. :class:`PlantLoop` (usv_mj/fastloop_plan.py) packs the Python objects'
state into arrays before a block and writes it back after, and draws the block's random numbers
beforehand in the Python loop's order.

A call from the block passes every array of its arguments' tuples by value, 7-11 machine words
each, so the block does not call what a scenario does not have (sensors, thrusters, fields,
observed references: ~1.0 us of an open-loop period's ~1.15 us went to such calls;
``python bench/profile_period.py``), and the record's calls, taken every tenth period or so, are
inlined (``inline="always"``): as calls their arguments stayed live across every period. The
rest stay calls, compiled once per process and shared by every block variant (inlining them all
made each variant's first compile 1.6-1.75x longer: the block-compiling tests' durations).
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.coupling import _f64, _i64
from usv_mj.fastloop import _OFF_CTRL, _OFF_NCON, _OFF_QPOS, _OFF_QVEL, _OFF_TIME, _i32, accumulate_tv, applied_tau, read_state
from usv_mj.coupling import _OFFSETS
from usv_mj.fastloop_borrow import borrowed
from usv_mj.fastloop_contacts import contacts_changed
from usv_mj.fastloop_guidance import guide
from usv_mj.fastloop_kernels import (allocate, clip, current_step, current_velocity, lumped_disturbance, mj_forward,
                                     mj_step, propeller_step, sensor_measure, wave_forces, wind_gust, wind_load)

_OFF_QACC = _OFFSETS["qacc"]


@numba.njit  # compiled into the block (cached there: fastloop_cache)
def gather_group(group, eta, nu, tau_applied, ref):
    """A group's rows of eta, nu, tau_applied and ref into its scratch (``group`` as
    usv_mj/fastloop_plan.py's ``_groups`` builds it: index, eta, nu, tau, ref, Delta_hat, tau out, ...)."""
    index, eta_g, nu_g, tau_g, ref_g = group[0], group[1], group[2], group[3], group[4]
    for r in range(index.shape[0]):
        i = index[r]
        eta_g[r] = eta[i]
        nu_g[r] = nu[i]
        tau_g[r] = tau_applied[i]
        ref_g[r] = ref[i]


@numba.njit  # compiled into the block (cached there: fastloop_cache)
def scatter_rows(index, rows, out):
    for r in range(index.shape[0]):
        out[index[r]] = rows[r]


@numba.njit  # compiled into the block (cached there: fastloop_cache)
def measure(t, eta_true, nu_true, eta, nu, sen, xi, x0):
    """Simulation.measure: vessels with a sensor get their measurement, the others the truth."""
    vessel, times, samples, clock, bias, white, walk, latency, cap, out = sen
    eta[:] = eta_true
    nu[:] = nu_true
    for s in range(vessel.shape[0]):
        i = vessel[s]
        sensor_measure(t, eta_true[i], nu_true[i], xi[x0 + 10 * s:x0 + 10 * s + 10], times[s, :cap[s]],
                       samples[s, :cap[s]], clock[s], bias[s], white[s], walk[s], latency[s], out)
        for a in range(3):
            eta[i, a] = out[a]
            nu[i, a] = out[3 + a]
    return x0 + 10 * vessel.shape[0]


@numba.njit(inline="always")  # compiled into the block (cached there: fastloop_cache)
def called(sen, thr, cur, wnd, gui):
    """(sensors, thrusters, fields, observed references): which of those calls :func:`plant_block`
    makes for a scenario (a call that would do nothing is not made: the module docstring)."""
    return sen[0].shape[0] > 0, thr[0].shape[0] > 0, cur[0] or wnd[0][0] != 0, gui[0]


@numba.njit(inline="always")  # compiled into the block (cached there: fastloop_cache)
def measured(sensed, t, eta_true, nu_true, eta, nu, sen, xi, x0):
    """:func:`measure` if there are sensors (``sensed``), else the truth, without the call."""
    if sensed:
        return measure(t, eta_true, nu_true, eta, nu, sen, xi, x0)
    eta[:] = eta_true
    nu[:] = nu_true
    return x0


@numba.njit(inline="always")  # compiled into the block (cached there: fastloop_cache)
def actuated(thrusters, ctrl, ctrl_index, tau, gen, thr):
    """:func:`actuate`, then :func:`allocate_thrusters` if there are thrusters (``thrusters``)."""
    actuate(ctrl, ctrl_index, tau, gen)
    if thrusters:
        allocate_thrusters(ctrl, ctrl_index, tau, thr)


@numba.njit  # compiled into the block (cached there: fastloop_cache)
def actuate(ctrl, ctrl_index, tau, gen):
    """The actuator commands of one control period's generalized-force vessels: tau, clipped to
    their limits (then the thrusters': :func:`allocate_thrusters`)."""
    gvessel, limits, has_limits = gen
    for g in range(gvessel.shape[0]):
        i = gvessel[g]
        for a in range(3):
            value = clip(tau[i, a], -limits[g, a], limits[g, a]) if has_limits else tau[i, a]
            ctrl[ctrl_index[i, a]] = value


@numba.njit  # compiled into the block (cached there: fastloop_cache)
def allocate_thrusters(ctrl, ctrl_index, tau, thr):
    """The thruster vessels' commands of one control period: allocation, then propeller dynamics."""
    (tvessel, weights, gain, offset, gain_flat, amat, f_min, f_max, tol, k_forward, k_reverse, n_max, decay,
     rate_dt, dynamics, shaft, wt, cand, f_cmd, thrust) = thr
    for q in range(tvessel.shape[0]):
        i = tvessel[q]
        allocate(tau[i], weights[q], gain[q, 0], offset[q], gain_flat[q], amat[q], f_min[q], f_max[q], tol[q],
                 wt, cand, f_cmd)
        if dynamics[q]:
            propeller_step(f_cmd, shaft[q], f_min[q], f_max[q], k_forward[q], k_reverse[q], n_max[q], decay[q],
                           rate_dt[q], thrust)
        else:
            thrust[:] = f_cmd
        for a in range(thrust.shape[0]):
            ctrl[ctrl_index[i, a]] = thrust[a]


@numba.njit  # compiled into the block (cached there: fastloop_cache)
def fields(t, eta, nu, current, external, cur, wnd, wav, xi, x0):
    """Environment.update: the current, then the wind and the waves (in ``wnd[0]``'s order)."""
    on, members, state, params, gradient, origin, varying, scratch, vel = cur
    if on:
        current[:] = 0.0
        if varying:
            current_step(state, params, xi[x0:x0 + 2])
            x0 += 2
        for i in members:
            current_velocity(state, params, gradient, origin, eta[i, :2], scratch, vel)
            current[i, 0] = current[i, 0] + vel[0]
            current[i, 1] = current[i, 1] + vel[1]
    order, wmembers, mode, omega, phase, amplitude, gm, wparams, coef, wscratch = wnd
    vmembers, comp, fk, drift, hull, flags, force, gves, gstart, mats, gy, gout = wav
    if order[0] == 0:
        return x0
    external[:] = 0.0
    for slot in range(order.shape[0]):
        if order[slot] == 1:  # wind: Wind.step then Wind.force
            if mode == 2:
                gm[0] = wparams[0] * gm[0] + wparams[1] * xi[x0]
                x0 += 1
            v = wparams[2] + wind_gust(t, mode, omega, phase, amplitude, gm[0], wscratch)
            vw0, vw1 = v * wparams[3], v * wparams[4]
            for m in range(wmembers.shape[0]):
                i = wmembers[m]
                wind_load(eta[i, 2], nu[i, 0], nu[i, 1], vw0, vw1, coef[m], force)
                for a in range(3):
                    external[i, a] = external[i, a] + force[a]
        elif order[slot] == 2:  # Waves.force per hull group g: the vessels gves[gstart[g]:gstart[g + 1]]
            for g in range(gstart.shape[0] - 1):
                rows = gves[gstart[g]:gstart[g + 1]]
                wave_forces(t, eta, rows, comp, fk[g], drift[g], hull[g], flags, mats, gy, gout)
                for r in range(rows.shape[0]):
                    for a in range(3):
                        external[rows[r], a] = external[rows[r], a] + gout[r, a]
    return x0


@numba.njit(inline="always")  # compiled into the block (cached there: fastloop_cache)
def bad_state(qpos, qvel, dof, warn, limit):
    """Simulation._check_state's test: MuJoCo's bad-qpos/qvel/qacc warnings (``warn``: the
    warning counters from mjWARN_BADQPOS's, int32 at a stride of 2), or a planar coordinate or
    velocity non-finite or beyond ``limit``."""
    for w in range(3):
        if warn[2 * w] != 0:
            return True
    for i in range(dof.shape[0]):
        for a in range(3):
            if not (abs(qpos[dof[i] + a]) < limit and abs(qvel[dof[i] + a]) < limit):
                return True
    return False


@numba.njit(inline="always")  # compiled into the block (cached there: fastloop_cache)
def record_row(r, t, row, rec, work, held, tau, delta_hat, ctrl, ctrl_index, ref, qacc, qpos, dof, model_addr,
               data_addr):
    """Simulation.log_record into row ``r`` of the records ``rec`` (usv_mj/fastloop_records.py):
    the state, tau, the true Delta (mj_forward), the estimates, ctrl, the laws' internals (copied
    from their addresses). Returns 3 for a speed above max_speed, 4 for a non-finite core field
    (what the envelope and the run's FiniteRecords stop on), else 0."""
    times, rows, core, rctrl, mass_inv = rec[0], rec[1], rec[2], rec[3], rec[8]
    times[r], rows[r] = t, row
    core[r, 0], core[r, 1], core[r, 2], core[r, 3] = work[0], work[1], held, tau
    mj_forward(model_addr, data_addr)
    lumped_disturbance(qacc, qpos, dof, mass_inv, held, core[r, 4])
    core[r, 5], core[r, 6], core[r, 7] = delta_hat, work[2], work[3]
    finite = True
    for i in range(ctrl_index.shape[0]):
        for a in range(ctrl_index.shape[1]):
            rctrl[r, i, a] = ctrl[ctrl_index[i, a]]
            finite = finite and np.isfinite(rctrl[r, i, a])
    return record_tail(r, rec, work, ref, finite)


@numba.njit  # compiled into the blocks (fastloop_cache, fastloop_plan6)
def record_tail(r, rec, work, ref, finite):
    """The end of a record (:func:`record_row`, fastloop_plant6.record6): the internals copied
    from their addresses, then the checks: 3 for a speed above max_speed, 4 for a non-finite core
    field or reference (``finite``: so far), else 0."""
    core, addr, length, offset, rint, max_speed = rec[2], rec[4], rec[5], rec[6], rec[7], rec[9]
    for q in range(addr.shape[0]):
        rint[r, offset[q]:offset[q] + length[q]] = _f64(addr[q], length[q])
    speeding = False
    for i in range(core.shape[2]):
        speeding = speeding or np.hypot(work[1, i, 0], work[1, i, 1]) > max_speed
        for a in range(3):
            finite = finite and np.isfinite(ref[i, 0, a]) and np.isfinite(ref[i, 1, a])
            for f in range(6):
                finite = finite and np.isfinite(core[r, f, i, a])
    return 3 if speeding else 0 if finite else 4


@numba.njit(nogil=True)  # the writer thread encodes the log while a block runs
def plant_block(model_addr, data_addr, periods, substeps, skip, dt, dof, bmat, ctrl_index,
                ref_table, ref_row, obs_kernel, obs_state, ctl_kernel, ctl_state,
                work, delta_hat, tau, held, tv, current, external, gen, thr, sen, cur, wnd, wav, orc, gui, con, xi, logs):
    """Up to ``periods`` control periods with the plant; return (periods completed, why it
    stopped, records written). ``skip`` 1: the first period's control step is done, 2: its
    record too. ``work`` (5, n, 3) scratch: true eta, nu, measured eta, nu, applied tau; ``orc`` =
    (on, M^-1, the oracle's delta_true): the true Delta through mj_forward before the observer;
    ``gui`` the observed references (fastloop_guidance.guide, which writes their rows of
    ``ref_table``); ``xi`` the block's normals in the Python loop's order. ``logs`` = (period of
    the first period modulo ``every``, ``every``, warning counters, numeric limit, records): at
    every ``every``-th period the block records (:func:`record_row`), stopping first on a bad
    state (why 2, that period's control done) and after the record on a speed above max_speed
    or a non-finite record (3, 4). Why 1: the touching pairs changed (``con``,
    usv_mj/fastloop_contacts.py), after its period's physics; 0: all done."""
    # Without reference counts (usv_mj/fastloop_borrow.py): the caller holds every array meanwhile.
    obs_state, ctl_state = borrowed((obs_state, ctl_state))
    (dof, bmat, ctrl_index, ref_table, work, delta_hat, tau, held, tv, current, external, gen, thr, sen, cur, wnd, wav,
     orc, gui, con, xi, logs) = borrowed((dof, bmat, ctrl_index, ref_table, work, delta_hat, tau, held, tv, current,
                                          external, gen, thr, sen, cur, wnd, wav, orc, gui, con, xi, logs))
    ptrs = _i64(data_addr, _OFF_TIME // 8 + 4096)
    big = 1 << 30
    qpos, qvel, ctrl = _f64(ptrs[_OFF_QPOS // 8], big), _f64(ptrs[_OFF_QVEL // 8], big), _f64(ptrs[_OFF_CTRL // 8], big)
    qacc = _f64(ptrs[_OFF_QACC // 8], big)
    oracle, mass_inv, truth = orc
    phase, every, warn, limit, rec = logs
    clock, ncon = _f64(data_addr + _OFF_TIME, 1), _i32(data_addr + _OFF_NCON, 1)
    eta_true, nu_true, eta, nu, tau_applied = work[0], work[1], work[2], work[3], work[4]
    sensed, thrusters, fielded, guided = called(sen, thr, cur, wnd, gui)
    x0, r = 0, 0
    for j in range(periods):
        t = clock[0]
        if j > 0 or skip == 0:
            read_state(qpos, qvel, dof, eta_true, nu_true)
            x0 = measured(sensed, t, eta_true, nu_true, eta, nu, sen, xi, x0)
            applied_tau(bmat, ctrl, ctrl_index, tau_applied)
            if guided:
                guide(t, j, eta, nu, tau_applied, delta_hat, ref_table, ref_row, gui)  # observed references' rows
            if oracle:  # Simulation.lumped_disturbance, then set_truth
                mj_forward(model_addr, data_addr)
                lumped_disturbance(qacc, qpos, dof, mass_inv, tau_applied, truth)
            obs_kernel(eta, nu, tau_applied, dt, delta_hat, *obs_state)
            ctl_kernel(eta, nu, ref_table[ref_row + j], delta_hat, dt, tau, *ctl_state)
            actuated(thrusters, ctrl, ctrl_index, tau, gen, thr)
            applied_tau(bmat, ctrl, ctrl_index, held)
            accumulate_tv(tv, held, tau, False)
            x0 = fields(t, eta_true, nu_true, current, external, cur, wnd, wav, xi, x0) if fielded else x0
        if (phase + j) % every == 0 and (j > 0 or skip < 2):
            if bad_state(qpos, qvel, dof, _i32(warn, 5), limit):
                return j, 2, r
            why = record_row(r, t, ref_row + j, rec, work, held, tau, delta_hat, ctrl, ctrl_index,
                             ref_table[ref_row + j], qacc, qpos, dof, model_addr, data_addr)
            r += 1
            if why:
                return j, why, r
        for _ in range(substeps):
            mj_step(model_addr, data_addr)
        if (ncon[0] > 0 or con[3][0] > 0) and contacts_changed(con, ncon[0]):
            return j + 1, 1, r
    return periods, 0, r
