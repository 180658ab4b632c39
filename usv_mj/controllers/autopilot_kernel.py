"""The heading autopilot's law compiled (numba) and its numpy twin, bit for bit.

:func:`autopilot_step` is one :meth:`HeadingAutopilot.compute` for a fleet in the compiled-loop
protocol of :class:`usv_mj.controllers.common.Controller` (``kernel(eta, nu, ref, delta_hat, dt,
tau_out, *state)``); :func:`autopilot_numpy` is the same arithmetic in numpy, operation for
operation (no matmul or einsum, whose summation order and fused multiply-adds are the BLAS's),
so the two agree to the last bit (``tests/test_autopilot.py``). The law is documented in
:mod:`usv_mj.controllers.autopilot`; the allocation is :class:`usv_mj.actuation.ThrustAllocator`'s
(the all-free least-squares candidate where feasible, else the feasible active set of least cost),
on its precomputed gains.
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.controllers.common import check_controller_shapes

__all__ = ["HULL_KEYS", "autopilot_step", "autopilot_numpy"]

# Columns of the packed hull array (n, 21), in the order the kernel reads them.
HULL_KEYS = ("m", "x_g", "X_udot", "Y_vdot", "Y_rdot", "N_vdot", "X_u", "X_uu", "X_uuu", "Y_v", "Y_vv", "Y_rv",
             "Y_r", "Y_vr", "Y_rr", "N_v", "N_vv", "N_rv", "N_r", "N_vr", "N_rr")
SATURATED = 1e-6  # N, N m: an axis whose allocated force differs this much from the command saturates


@numba.njit(cache=True)
def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@numba.njit(cache=True)
def _loads(h, u, v, r):
    """[(C(nu) + D(nu)) nu]_1 and _3 (the arithmetic of hydrodynamics.coriolis + damping)."""
    au, av, ar = abs(u), abs(v), abs(r)
    y_rdot = 0.5 * (h[4] + h[5])
    a13 = -h[0] * (h[1] * r + v) + (h[3] * v + y_rdot * r)
    a23 = h[0] * u + -h[2] * u
    d11 = -h[6] - h[7] * au - h[8] * u * u
    d32 = -h[15] - h[16] * av - h[17] * ar
    d33 = -h[18] - h[19] * av - h[20] * ar
    x = d11 * u + 0.0 * v + a13 * r
    n = -a13 * u + (-a23 + d32) * v + d33 * r
    return x, n


@numba.njit(cache=True)
def _allocate(tau0, tau2, w, gain, offset, amat, bmat, bounds, f):
    """ThrustAllocator.allocate of [tau0, 0, tau2] into ``f`` (k,); returns the achieved B f."""
    k = f.shape[0]
    wt0, wt2 = tau0 * w[0], tau2 * w[2]
    best, best_cost = -1, np.inf
    for p in range(gain.shape[0]):
        feasible, cost = True, 0.0
        for i in range(k):
            f[i] = gain[p, i, 0] * wt0 + gain[p, i, 1] * 0.0 + gain[p, i, 2] * wt2 + offset[p, i]
            feasible &= bounds[2, i] <= f[i] <= bounds[3, i]
        if p == 0 and feasible:
            best = 0
            break
        if feasible:
            for c in range(3):
                res = -(wt0 if c == 0 else (0.0 if c == 1 else wt2))
                acc = 0.0
                for i in range(k):
                    acc += f[i] * amat[c, i]
                res = acc + res
                cost += res * res
            if cost < best_cost:
                best, best_cost = p, cost
    x = y = n = 0.0
    for i in range(k):
        fi = gain[best, i, 0] * wt0 + gain[best, i, 1] * 0.0 + gain[best, i, 2] * wt2 + offset[best, i]
        f[i] = min(max(fi, bounds[0, i]), bounds[1, i])
        x += f[i] * bmat[0, i]
        y += f[i] * bmat[1, i]
        n += f[i] * bmat[2, i]
    return x, y, n


@numba.njit(cache=True)
def autopilot_step(eta, nu, ref, delta_hat, dt, tau_out, p, hull, coef, mass, state, internals, gain, offset,
                   amat, bmat, bounds, f):
    """One compute; ``p`` = [reference model?, w_r^3, (2 zeta_r + 1), w_r, r_max, fixed speed?, speed,
    T_u, surge bandwidth l, feed-forward?, allocation weights x3, cancel loads?]; ``coef`` (n, 7) = m_psi, m_u,
    d_r, K_p, K_d, K_i, -X_u; ``state``
    (n, 6) = psi_d, r_d, a_d, u_d, int psi, int u; ``internals`` (n, 5) = psi_d, r_d, u_d, saturated X, N;
    the allocator's ``gain`` (P, k, 3), ``offset`` (P, k), W B ``amat`` and B ``bmat`` (3, k), ``bounds``
    (4, k) = f_min, f_max and both with the feasibility tolerance; ``f`` (k,) scratch."""
    check_controller_shapes(eta, nu, ref, delta_hat, tau_out)
    lam = p[8]
    for i in range(eta.shape[0]):
        psi, r, a = state[i, 0], state[i, 1], state[i, 2]
        if p[0] != 0.0:
            jerk = p[1] * _wrap(ref[i, 0, 2] - psi) - p[2] * p[3] * p[3] * r - p[2] * p[3] * a
            r_new = min(max(r + dt * a, -p[4]), p[4])
            state[i, 0], state[i, 1] = psi + dt * r, r_new
            state[i, 2] = 0.0 if abs(r_new) >= p[4] else a + dt * jerk
        else:
            state[i, 0], state[i, 1], state[i, 2] = ref[i, 0, 2], 0.0, 0.0
        speed = np.hypot(ref[i, 1, 0], ref[i, 1, 1]) if p[5] == 0.0 else p[6]
        u_rate = (speed - state[i, 3]) / p[7]
        state[i, 3] += dt * u_rate
        psi_d, r_d, a_d, u_d = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
        e_psi, e_r, e_u = _wrap(eta[i, 2] - psi_d), nu[i, 2] - r_d, nu[i, 0] - u_d
        damp_u, load_n = _loads(hull[i], nu[i, 0], nu[i, 1], nu[i, 2])
        c = coef[i]
        cancel_u, cancel_n = (damp_u, load_n - c[2] * nu[i, 2]) if p[13] != 0.0 else (c[6] * u_d, 0.0)
        tau0 = c[1] * (u_rate - 2 * lam * e_u - lam * lam * state[i, 5]) + cancel_u
        tau2 = c[0] * a_d + c[2] * r_d + cancel_n - c[3] * e_psi - c[4] * e_r - c[5] * state[i, 4]
        if p[9] != 0.0:      # tau_d = M (R^T Delta_hat - S(r) nu) + (C + D) nu, the external part
            cs, sn = np.cos(eta[i, 2]), np.sin(eta[i, 2])
            b0 = cs * delta_hat[i, 0] - -sn * delta_hat[i, 1] + nu[i, 2] * nu[i, 1]
            b1 = -sn * delta_hat[i, 0] + cs * delta_hat[i, 1] - nu[i, 2] * nu[i, 0]
            tau0 -= mass[i, 0, 0] * b0 + mass[i, 0, 1] * b1 + mass[i, 0, 2] * delta_hat[i, 2] + damp_u
            tau2 -= mass[i, 2, 0] * b0 + mass[i, 2, 1] * b1 + mass[i, 2, 2] * delta_hat[i, 2] + load_n
        x, y, n = _allocate(tau0, tau2, p[10:13], gain, offset, amat, bmat, bounds, f)
        sat_x, sat_n = abs(x - tau0) > SATURATED, abs(n - tau2) > SATURATED
        state[i, 5] += 0.0 if sat_x else dt * e_u
        state[i, 4] += 0.0 if sat_n else dt * e_psi
        internals[i, 0], internals[i, 1], internals[i, 2] = psi_d, r_d, u_d
        internals[i, 3] = 1.0 if sat_x else 0.0
        internals[i, 4] = 1.0 if sat_n else 0.0
        tau_out[i, 0], tau_out[i, 1], tau_out[i, 2] = x, y, n


def _wrap_np(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _reference_np(psi_r, dt, p, state):
    psi, r, a = state[:, 0].copy(), state[:, 1].copy(), state[:, 2].copy()
    if p[0] == 0.0:
        state[:, 0], state[:, 1], state[:, 2] = psi_r, 0.0, 0.0
        return
    jerk = p[1] * _wrap_np(psi_r - psi) - p[2] * p[3] * p[3] * r - p[2] * p[3] * a
    r_new = np.minimum(np.maximum(r + dt * a, -p[4]), p[4])
    state[:, 0], state[:, 1] = psi + dt * r, r_new
    state[:, 2] = np.where(np.abs(r_new) >= p[4], 0.0, a + dt * jerk)


def _loads_np(h, u, v, r):
    au, av, ar = np.abs(u), np.abs(v), np.abs(r)
    y_rdot = 0.5 * (h[:, 4] + h[:, 5])
    a13 = -h[:, 0] * (h[:, 1] * r + v) + (h[:, 3] * v + y_rdot * r)
    a23 = h[:, 0] * u + -h[:, 2] * u
    d11 = -h[:, 6] - h[:, 7] * au - h[:, 8] * u * u
    d32 = -h[:, 15] - h[:, 16] * av - h[:, 17] * ar
    d33 = -h[:, 18] - h[:, 19] * av - h[:, 20] * ar
    return d11 * u + 0.0 * v + a13 * r, -a13 * u + (-a23 + d32) * v + d33 * r


def _allocate_np(tau0, tau2, w, gain, offset, amat, bmat, bounds):
    wt0, wt2 = tau0 * w[0], tau2 * w[2]
    cand = [[gain[p, i, 0] * wt0 + gain[p, i, 1] * 0.0 + gain[p, i, 2] * wt2 + offset[p, i]
             for i in range(gain.shape[1])] for p in range(gain.shape[0])]
    ok = [np.all([(bounds[2, i] <= c[i]) & (c[i] <= bounds[3, i]) for i in range(len(c))], axis=0) for c in cand]
    cost = []
    for c, feasible in zip(cand, ok):
        total = 0.0
        for row, want in enumerate((wt0, 0.0 * wt0, wt2)):
            acc = 0.0
            for i in range(len(c)):
                acc = acc + c[i] * amat[row, i]
            res = acc + -want
            total = total + res * res
        cost.append(np.where(feasible, total, np.inf))
    best = np.where(ok[0], 0, np.argmin(np.array(cost), axis=0))
    f = [np.minimum(np.maximum(np.choose(best, [c[i] for c in cand]), bounds[0, i]), bounds[1, i])
         for i in range(gain.shape[1])]
    out = []
    for row in range(3):
        acc = 0.0
        for i in range(len(f)):
            acc = acc + f[i] * bmat[row, i]
        out.append(acc)
    return out


def autopilot_numpy(eta, nu, ref, delta_hat, dt, tau_out, p, hull, coef, mass, state, internals, gain, offset,
                    amat, bmat, bounds, f):
    """:func:`autopilot_step` in numpy, vectorised over the vessels (the readable twin)."""
    lam = p[8]
    _reference_np(ref[:, 0, 2], dt, p, state)
    speed = np.hypot(ref[:, 1, 0], ref[:, 1, 1]) if p[5] == 0.0 else np.full(eta.shape[0], p[6])
    u_rate = (speed - state[:, 3]) / p[7]
    state[:, 3] += dt * u_rate
    psi_d, r_d, a_d, u_d = (state[:, k].copy() for k in range(4))
    e_psi, e_r, e_u = _wrap_np(eta[:, 2] - psi_d), nu[:, 2] - r_d, nu[:, 0] - u_d
    damp_u, load_n = _loads_np(hull, nu[:, 0], nu[:, 1], nu[:, 2])
    c = coef.T
    cancel_u, cancel_n = (damp_u, load_n - c[2] * nu[:, 2]) if p[13] != 0.0 else (c[6] * u_d, 0.0 * u_d)
    tau0 = c[1] * (u_rate - 2 * lam * e_u - lam * lam * state[:, 5]) + cancel_u
    tau2 = c[0] * a_d + c[2] * r_d + cancel_n - c[3] * e_psi - c[4] * e_r - c[5] * state[:, 4]
    if p[9] != 0.0:
        cs, sn = np.cos(eta[:, 2]), np.sin(eta[:, 2])
        b0 = cs * delta_hat[:, 0] - -sn * delta_hat[:, 1] + nu[:, 2] * nu[:, 1]
        b1 = -sn * delta_hat[:, 0] + cs * delta_hat[:, 1] - nu[:, 2] * nu[:, 0]
        tau0 = tau0 - (mass[:, 0, 0] * b0 + mass[:, 0, 1] * b1 + mass[:, 0, 2] * delta_hat[:, 2] + damp_u)
        tau2 = tau2 - (mass[:, 2, 0] * b0 + mass[:, 2, 1] * b1 + mass[:, 2, 2] * delta_hat[:, 2] + load_n)
    x, y, n = _allocate_np(tau0, tau2, p[10:13], gain, offset, amat, bmat, bounds)
    sat_x, sat_n = np.abs(x - tau0) > SATURATED, np.abs(n - tau2) > SATURATED
    state[:, 5] += np.where(sat_x, 0.0, dt * e_u)
    state[:, 4] += np.where(sat_n, 0.0, dt * e_psi)
    internals[:, 0], internals[:, 1], internals[:, 2] = psi_d, r_d, u_d
    internals[:, 3], internals[:, 4] = sat_x, sat_n
    tau_out[:, 0], tau_out[:, 1], tau_out[:, 2] = x, y, n
