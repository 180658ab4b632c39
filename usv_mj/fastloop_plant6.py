"""The compiled control loop of a fleet of 6-DOF vessels (the Otter, usv_mj/coupling6.py).

:func:`otter_block` is :func:`usv_mj.fastloop_plant.plant_block` for 6-DOF hulls: per control
period what ``Simulation.step_control`` does for them -- the planar view of the free joints'
state (:func:`usv_mj.coupling6.world_states`), the applied thrust wrench of the shaft speeds
(MuJoCo's filter states, ``act``), the law (Fossen's heading autopilot,
usv_mj/controllers/heading_autopilot.py, or an open-loop shaft-speed schedule,
usv_mj/controllers/propeller_schedule.py), the propeller allocation
(``usv_mj.actuation.PropellerAllocation``), the held wrench, the total variation and the current
(into ``Coupling6.current`` as NED [V_c, beta_c]) -- then the physics; at log instants it writes
``Simulation.log_record``'s record (eta6, nu6 and the 6-DOF Delta included) into
:class:`usv_mj.fastloop_plan6.Records6`. Every operation repeats its Python twin's: scalar Python
arithmetic as scalar code, numpy's ``@`` as the same OpenBLAS call numpy makes
(usv_mj/fastloop_kernels.py), MuJoCo's ``mju_quat2Mat`` called itself; so the results are the
same bits (tests/test_fastloop_plant6.py). usv_mj/fastloop_plan6.py packs the arrays.
"""
from __future__ import annotations

import ctypes
import math

import llvmlite.binding as llvm
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from usv_mj.coupling import _f64
from usv_mj.coupling6 import world_states
from usv_mj.environment import waves6 as _waves6
from usv_mj.fastloop import _i32, accumulate_tv
from usv_mj.fastloop_borrow import borrowed
from usv_mj.fastloop_contacts import contacts_changed
from usv_mj.fastloop_kernels import _MUJOCO, NO_TRANS, blas_ddot, blas_dgemv, clip, mj_forward, mj_step
from usv_mj.controllers.autopilot_kernel import autopilot_step
from usv_mj.fastloop_guidance import guide
from usv_mj.fastloop_plant import fields, record_tail

llvm.add_symbol("usv_mj_mju_quat2mat", ctypes.cast(_MUJOCO.mju_quat2Mat, ctypes.c_void_p).value)
_PTR = ir.IntType(8).as_pointer()
_TOLERANCE = 1e-9  # usv_mj/controllers/propeller_schedule.py TIME_TOLERANCE (row_at)


@intrinsic
def quat2mat(typingctx, res, quat):
    """MuJoCo's mju_quat2Mat(res, quat) on the addresses of 9 and 4 doubles."""
    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [_PTR, _PTR]),
                                            "usv_mj_mju_quat2mat")
        builder.call(fn, [builder.inttoptr(args[0], _PTR), builder.inttoptr(args[1], _PTR)])
        return context.get_dummy_value()
    return types.void(types.intp, types.intp), codegen


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def sat(x, lo, hi):
    """Python's min(max(x, lo), hi) (each keeps its first operand unless the other is strictly beyond)."""
    y = lo if lo > x else x
    return hi if hi < y else y


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def wrench(n0, n1, prop, out):
    """PropellerAllocation.wrench of shaft speeds (n0, n1); ``prop`` = k_pos, k_neg, l1, l2, n_min, n_max."""
    a, b = sat(n0, prop[4], prop[5]), sat(n1, prop[4], prop[5])
    t1 = (prop[0] if a > 0 else prop[1]) * a * abs(a)
    t2 = (prop[0] if b > 0 else prop[1]) * b * abs(b)
    out[0], out[1], out[2] = t1 + t2, 0.0, prop[2] * t1 + prop[3] * t2


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def allocate2(tau, binv_addr, alloc, x2, u2, ctrl, ids):
    """PropellerAllocation.allocate of one vessel's tau into ctrl[ids]; ``alloc`` = n_min, n_max,
    k_pos / k_neg, astern k_neg?; u = B^-1 [X, -N] is numpy's matmul (dgemv)."""
    x2[0], x2[1] = tau[0], -tau[2]
    blas_dgemv(NO_TRANS, 2, 2, binv_addr, 2, x2.ctypes.data, u2.ctypes.data)
    for a in range(2):
        u = u2[a]
        sign = 1.0 if u > 0 else (-1.0 if u < 0 else (0.0 if u == 0 else u))
        n = sign * np.sqrt(abs(u))
        if alloc[3] != 0.0 and u < 0:
            n = -np.sqrt(abs(u) * alloc[2])
        ctrl[ids[a]] = clip(n, alloc[0], alloc[1])


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def row_at(times, t):
    """usv_mj/controllers/propeller_schedule.py row_at: the last row whose time is <= t (+ tolerance)."""
    x, count = t + _TOLERANCE, 0
    for k in range(times.shape[0]):
        if times[k] <= x:
            count += 1
    return max(count - 1, 0)


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def ssa(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def autopilot(eta, nu, psi_ref, gains, state, int_psi, int_r, tau):
    """HeadingAutopilotController.compute (HeadingAutopilot.moment per vessel); ``gains`` = tau_X,
    Kp, Kd, Ki, h, w_d^3, (2 zeta_d + 1) w_d^2, (2 zeta_d + 1) w_d, r_max; ``state`` (n, 4) = z,
    psi_d, r_d, a_d (NED); the internals psi_d, r_d (world) into ``int_psi``, ``int_r``."""
    tau_x, kp, kd, ki, h, w3, c2, c1, r_max = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5], \
        gains[6], gains[7], gains[8]
    for i in range(eta.shape[0]):
        psi, r = -eta[i, 2], -nu[i, 2]
        z, psi_d, r_d, a_d = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
        e_psi, e_r = ssa(psi - psi_d), r - r_d
        tau_n = -kp * e_psi - kd * e_r - ki * z
        z += h * e_psi
        j_d = w3 * (psi_ref - psi_d) - c2 * r_d - c1 * a_d
        psi_d += h * r_d
        r_d += h * a_d
        a_d += h * j_d
        r_d = sat(r_d, -r_max, r_max)
        state[i, 0], state[i, 1], state[i, 2], state[i, 3] = z, psi_d, r_d, a_d
        tau[i, 0], tau[i, 1], tau[i, 2] = tau_x, 0.0, -tau_n
        int_psi[i], int_r[i] = -psi_d, -r_d


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def planar_state(qpos, qvel, ves, eta, nu):
    """Plant.state of a 6-DOF fleet: eta = eta6[:, (0, 1, 5)], nu = nu6[:, (0, 1, 5)] (world z up / FLU)."""
    qadr, dadr, e6, v6 = ves[0], ves[1], ves[6], ves[7]
    world_states(qpos, qvel, qadr, dadr, e6, v6)
    for i in range(qadr.shape[0]):
        eta[i, 0], eta[i, 1], eta[i, 2] = e6[i, 0], e6[i, 1], e6[i, 5]
        nu[i, 0], nu[i, 1], nu[i, 2] = v6[i, 0], v6[i, 1], v6[i, 5]


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def control6(t, j, qpos, qvel, ctrl, act, ves, law, obs_hat, work, delta_hat, tau, held, tv, fld, xi, x0, table,
             row0, gui):
    """Simulation.step_control without the physics for a 6-DOF fleet (period ``j`` of a block: its
    reference row ``table[row0 + j]``, the observed ones written by fastloop_guidance.guide); returns
    the next normal's index. ``law`` = (mode, times, values, gains, state, internals psi_d, r_d, dt,
    the "autopilot" law's state): mode 0 Fossen's heading autopilot, 1 a shaft-speed schedule, 2
    the "autopilot" law (controllers/autopilot_kernel.py) on the propellers."""
    qadr, aadr, vact, prop, alloc, binv, x2, u2 = ves[0], ves[2], ves[3], ves[4], ves[5], ves[8], ves[9], ves[10]
    eta, nu = work[0], work[1]
    planar_state(qpos, qvel, ves, eta, nu)
    work[2][:] = eta  # no sensors: measured = true
    work[3][:] = nu
    for i in range(qadr.shape[0]):
        wrench(act[aadr[i, 0]], act[aadr[i, 1]], prop[i], work[4][i])
    guide(t, j, work[2], work[3], work[4], delta_hat, table, row0, gui)  # observed references' rows
    delta_hat[:] = obs_hat  # observer "none"
    mode, times, values, gains, state, int_psi, int_r, dt, ctl = law
    row = row_at(times, t)
    if mode != 1:
        if mode == 0:
            autopilot(eta, nu, values[row, 0], gains, state, int_psi, int_r, tau)
        else:
            autopilot_step(work[2], work[3], table[row0 + j], delta_hat, dt, tau, *ctl)
        for i in range(qadr.shape[0]):  # the vessels' propellers drive (compose._thrusters)
            allocate2(tau[i], binv.ctypes.data + 32 * i, alloc[i], x2, u2, ctrl, vact[i])
    else:  # commands = "actuators": the schedule's speeds, tau the wrench they hold (Simulation._command)
        for i in range(qadr.shape[0]):
            for a in range(vact.shape[1]):
                ctrl[vact[i, a]] = values[row, a]
            wrench(ctrl[vact[i, 0]], ctrl[vact[i, 1]], prop[i], tau[i])
    for i in range(qadr.shape[0]):
        wrench(ctrl[vact[i, 0]], ctrl[vact[i, 1]], prop[i], held[i])
    accumulate_tv(tv, held, tau, False)
    on, current, external, cur, wnd, wav, current6 = fld[:7]
    if on:  # Plant.update_environment: the fleet's world current, then NED [V_c, beta_c], then the sea
        x0 = fields(t, eta, nu, current, external, cur, wnd, wav, xi, x0)
        for i in range(qadr.shape[0]):
            current6[i, 0] = np.hypot(current[i, 0], current[i, 1])
            current6[i, 1] = np.arctan2(-current[i, 1], current[i, 0])
        sea6(t, ves[6], fld[7], external, fld[8], fld[9])
    return x0


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def sea6(t, e6, sea, external, wind, heights):
    """Plant._forces6 for one sea and, if ``wind``, the planar wind load ``external`` (n, 3) body FLU
    mirrored to FRD at the heights (n, 2) [H_F, H_L]: ``sea`` = (on, its vessel rows, packed
    components (rows, C.ROWS, K), packed rectangles (rows, E.ROWS, R), the wrench scratch (6,),
    Coupling6.external_force)."""
    on, rows, comp, elem, out, ext = sea
    if not (on or wind):
        return
    ext[:] = 0.0
    if wind:
        for i in range(ext.shape[0]):
            ext[i, 0], ext[i, 1], ext[i, 5] = external[i, 0], -external[i, 1], -external[i, 2]
            ext[i, 3], ext[i, 4] = heights[i, 1] * -external[i, 1], -heights[i, 0] * external[i, 0]
    if not on:
        return
    for m in range(rows.shape[0]):
        i = rows[m]
        wave_wrench(t, e6[i, 0] * 1.0, e6[i, 1] * -1.0, e6[i, 5] * -1.0, comp[m], elem[m], out)  # world -> NED
        for a in range(6):
            ext[i, a] += out[a]


# usv_mj/environment/waves6.py's wrench_kernel (what Waves6.force6 calls compiled), the same code object
# compiled into the block with its _sinc_j1 (the block is cached there: fastloop_plan6.cached_block).
_sinc_j1 = numba.njit(_waves6._sinc_j1)
wave_wrench = numba.njit(type(_waves6.wrench_kernel)(_waves6.wrench_kernel.__code__,
                                                      {**vars(_waves6), "_sinc_j1": _sinc_j1}, "wave_wrench"))


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def bad_state6(qpos, qvel, ves, warn, limit):
    """Simulation._check_state's test: MuJoCo's bad-state warnings, or a free joint's qpos (7) or
    qvel (6) non-finite or beyond ``limit`` (Plant.exploded)."""
    for w in range(3):
        if warn[2 * w] != 0:
            return True
    qadr, dadr = ves[0], ves[1]
    for i in range(qadr.shape[0]):
        for a in range(7):
            if not abs(qpos[qadr[i] + a]) < limit:
                return True
        for a in range(6):
            if not abs(qvel[dadr[i] + a]) < limit:
                return True
    return False


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def delta6(qpos, qacc, ves, mass_inv, tau, out, model_addr, data_addr):
    """Plant.lumped_disturbance of 6-DOF rows (after mj_forward): world acceleration of the origin,
    world z angular acceleration, minus R(yaw) M^-1 tau (numpy's matmuls: dgemv, ddot)."""
    mj_forward(model_addr, data_addr)
    qadr, dadr, R, rot, v3, r3 = ves[0], ves[1], ves[11], ves[12], ves[13], ves[14]
    for i in range(qadr.shape[0]):
        qa, da = qadr[i], dadr[i]
        quat2mat(R.ctypes.data, qpos.ctypes.data + 8 * (qa + 3))
        yaw = np.arctan2(R[3], R[0])
        wz = blas_ddot(3, R.ctypes.data + 48, qacc.ctypes.data + 8 * (da + 3))
        blas_dgemv(NO_TRANS, 3, 3, mass_inv.ctypes.data + 72 * i, 3, tau.ctypes.data + 24 * i, v3.ctypes.data)
        c, s = np.cos(yaw), np.sin(yaw)
        rot[:] = 0.0
        rot[0], rot[1], rot[3], rot[4], rot[8] = c, -s, s, c, 1.0
        blas_dgemv(NO_TRANS, 3, 3, rot.ctypes.data, 3, v3.ctypes.data, r3.ctypes.data)
        out[i, 0], out[i, 1], out[i, 2] = qacc[da] - r3[0], qacc[da + 1] - r3[1], wz - r3[2]


@numba.njit  # compiled into the block (cached there: fastloop_plan6.cached_block)
def record6(r, t, row, rec, six, work, qpos, qvel, qacc, act, ctrl, ves, tau, delta_hat, ref, addrs):
    """Simulation.log_record of a 6-DOF fleet into row ``r`` of the records (Records6); returns 3
    for a speed above max_speed, 4 for a non-finite core field, else 0 (as fastloop_plant.record_row)."""
    times, rows, core, rctrl, mass_inv = rec[0], rec[1], rec[2], rec[3], rec[8]
    qadr, aadr, prop, ctrl_index, tau_rec = ves[0], ves[2], ves[4], ves[15], ves[16]
    times[r], rows[r] = t, row
    for i in range(qadr.shape[0]):
        wrench(act[aadr[i, 0]], act[aadr[i, 1]], prop[i], tau_rec[i])
    core[r, 0], core[r, 1], core[r, 2], core[r, 3] = work[0], work[1], tau_rec, tau
    delta6(qpos, qacc, ves, mass_inv, tau_rec, core[r, 4], addrs[0], addrs[1])
    core[r, 5], core[r, 6], core[r, 7] = delta_hat, work[2], work[3]
    finite = True
    for i in range(ctrl_index.shape[0]):
        for a in range(ctrl_index.shape[1]):
            rctrl[r, i, a] = ctrl[ctrl_index[i, a]] if ctrl_index[i, a] >= 0 else 0.0
            finite = finite and np.isfinite(rctrl[r, i, a])
    world_states(qpos, qvel, qadr, ves[1], six[r, 0], six[r, 1])
    return record_tail(r, rec, work, ref, finite)


@numba.njit(nogil=True)  # disk-cached as a generated module: fastloop_plan6.cached_block
def otter_block(addrs, mj, periods, substeps, skip, ves, law, obs_hat, work, delta_hat, tau, held, tv, fld,
                ref_table, ref_row, gui, con, xi, logs):
    """Up to ``periods`` control periods of a 6-DOF fleet; (periods completed, why it stopped,
    records written), as :func:`usv_mj.fastloop_plant.plant_block` (``skip``, ``logs``, why 0-4).
    ``addrs`` = (MjModel, MjData addresses); ``mj`` = (qpos, qvel, ctrl, qacc, act, address of
    time, of ncon); ``gui`` fastloop_guidance's; ``logs`` = plant_block's and the records' eta6, nu6 (capacity, 2, n, 6)."""
    # Without reference counts (usv_mj/fastloop_borrow.py): the caller holds every array meanwhile.
    (mj, ves, law, obs_hat, work, delta_hat, tau, held, tv, fld, ref_table, gui, con, xi, logs) = borrowed(
        (mj, ves, law, obs_hat, work, delta_hat, tau, held, tv, fld, ref_table, gui, con, xi, logs))
    qpos, qvel, ctrl, qacc, act, time_addr, ncon_addr = mj
    clock, ncon = _f64(time_addr, 1), _i32(ncon_addr, 1)
    phase, every, warn, limit, rec, six = logs
    x0, r = 0, 0
    for j in range(periods):
        t = clock[0]
        if j > 0 or skip == 0:
            x0 = control6(t, j, qpos, qvel, ctrl, act, ves, law, obs_hat, work, delta_hat, tau, held, tv, fld, xi,
                          x0, ref_table, ref_row, gui)
        if (phase + j) % every == 0 and (j > 0 or skip < 2):
            if bad_state6(qpos, qvel, ves, _i32(warn, 5), limit):
                return j, 2, r
            why = record6(r, t, ref_row + j, rec, six, work, qpos, qvel, qacc, act, ctrl, ves, tau, delta_hat,
                          ref_table[ref_row + j], addrs)
            r += 1
            if why:
                return j, why, r
        for _ in range(substeps):
            mj_step(addrs[0], addrs[1])
        if (ncon[0] > 0 or con[3][0] > 0) and contacts_changed(con, ncon[0]):
            return j + 1, 1, r
    return periods, 0, r
