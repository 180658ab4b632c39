"""Numba twins of the per-control-period numpy code the compiled loop covers beyond the laws:
thrust allocation and propeller dynamics (usv_mj/actuation.py), the navigation sensors
(usv_mj/sensors.py), the current, wind and wave updates (usv_mj/environment/).

Each kernel repeats its numpy twin operation for operation, so the results are the same bits
(tests/test_fastloop2.py checks every kernel against its twin). Where the twin multiplies with
``@``, numpy calls OpenBLAS (with fused multiply-adds whose order a plain loop does not
reproduce): the kernels call the same OpenBLAS routine of numpy's own bundled library, with the
same arguments as numpy's matmul passes (``ddot`` for vector @ vector and a one-row matrix @
vector, ``dgemv`` for a one-row matrix @ matrix). Elementwise numpy (sin, cos, sqrt, clip, where)
gives the bits of the scalar libm calls numba makes; ``np.exp`` does not (numpy has its own SIMD
exp), so every exponential is computed once in numpy by the caller and passed in.

The BLAS routines and ``mj_step`` are external symbols (``llvm.add_symbol``) resolved when the code
is loaded, so the kernels cache on disk (no address is compiled in).
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_MUJOCO = ctypes.CDLL(str(next(Path(mujoco.__file__).parent.glob("libmujoco.so*"))))
_SYMBOLS = [("usv_mj_mj_step", _MUJOCO, "mj_step"), ("usv_mj_mj_forward", _MUJOCO, "mj_forward"),
            ("usv_mj_mj_step1", _MUJOCO, "mj_step1"), ("usv_mj_mj_step2", _MUJOCO, "mj_step2")]
# numpy's own OpenBLAS (the pip wheel's numpy.libs); another numpy build (another BLAS, other bits):
# BLAS_OK is False and the plant loop is not used (usv_mj/fastloop_plan.py), the Python loop runs.
_BLAS_FILES = sorted((Path(np.__file__).parent.parent / "numpy.libs").glob("libscipy_openblas64_*.so"))
BLAS_OK = len(_BLAS_FILES) == 1
if BLAS_OK:
    _BLAS = ctypes.CDLL(str(_BLAS_FILES[0]))
    BLAS_OK = all(hasattr(_BLAS, f) for f in ("scipy_cblas_ddot64_", "scipy_cblas_dgemv64_"))
    if BLAS_OK:
        _SYMBOLS += [("usv_mj_ddot", _BLAS, "scipy_cblas_ddot64_"), ("usv_mj_dgemv", _BLAS, "scipy_cblas_dgemv64_")]
for _name, _lib, _symbol in _SYMBOLS:
    llvm.add_symbol(_name, ctypes.cast(getattr(_lib, _symbol), ctypes.c_void_p).value)

_I64, _I32, _F64, _PTR = ir.IntType(64), ir.IntType(32), ir.DoubleType(), ir.IntType(8).as_pointer()
ROW_MAJOR, NO_TRANS, TRANS = 101, 111, 112  # CBLAS enums


@intrinsic
def blas_ddot(typingctx, n, x, y):
    """x . y over n contiguous doubles at addresses x, y (numpy's dot of 1-D arrays)."""
    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(_F64, [_I64, _PTR, _I64, _PTR, _I64]),
                                            "usv_mj_ddot")
        one = ir.Constant(_I64, 1)
        return builder.call(fn, [args[0], builder.inttoptr(args[1], _PTR), one, builder.inttoptr(args[2], _PTR), one])
    return types.float64(types.int64, types.intp, types.intp), codegen


@intrinsic
def blas_dgemv(typingctx, trans, m, n, a, lda, x, y):
    """y = op(A) x, A row-major m x n at address a (CBLAS dgemv, alpha 1, beta 0, unit strides)."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_I32, _I32, _I64, _I64, _F64, _PTR, _I64, _PTR, _I64, _F64, _PTR, _I64])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "usv_mj_dgemv")
        one = ir.Constant(_I64, 1)
        builder.call(fn, [ir.Constant(_I32, ROW_MAJOR), builder.trunc(args[0], _I32), args[1], args[2],
                          ir.Constant(_F64, 1.0), builder.inttoptr(args[3], _PTR), args[4],
                          builder.inttoptr(args[5], _PTR), one, ir.Constant(_F64, 0.0),
                          builder.inttoptr(args[6], _PTR), one])
        return context.get_dummy_value()
    return types.void(types.int64, types.int64, types.int64, types.intp, types.int64, types.intp, types.intp), codegen


def _model_data_call(name: str, doc: str):
    """An intrinsic calling MuJoCo's ``void name(const mjModel*, mjData*)`` on two addresses."""
    symbol = f"usv_mj_{name}"
    def call(typingctx, model, data):
        def codegen(context, builder, signature, args):
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [_PTR, _PTR]), symbol)
            builder.call(fn, [builder.inttoptr(args[0], _PTR), builder.inttoptr(args[1], _PTR)])
            return context.get_dummy_value()
        return types.void(types.intp, types.intp), codegen
    call.__name__ = call.__qualname__ = name
    call.__doc__ = doc
    return intrinsic(call)


mj_step = _model_data_call("mj_step", "MuJoCo's mj_step(m, d) on the addresses of an MjModel and an MjData.")
mj_forward = _model_data_call("mj_forward", "MuJoCo's mj_forward(m, d) on the addresses of an MjModel and an MjData.")
mj_step1 = _model_data_call("mj_step1", "MuJoCo's mj_step1(m, d) (the step up to the actuator forces).")
mj_step2 = _model_data_call("mj_step2", "MuJoCo's mj_step2(m, d) (the rest of an Euler step after mj_step1).")


@numba.njit(cache=True)
def lumped_disturbance(qacc, qpos, dof, mass_inv, tau, out):
    """The true Delta = eta'' - R M^-1 tau from MuJoCo's qacc (the one kernel: the plant's log record and the compiled loops)."""
    for i in range(dof.shape[0]):
        j = dof[i]
        c, s = np.cos(qpos[j + 2]), np.sin(qpos[j + 2])
        a0 = mass_inv[i, 0, 0] * tau[i, 0] + mass_inv[i, 0, 1] * tau[i, 1] + mass_inv[i, 0, 2] * tau[i, 2]
        a1 = mass_inv[i, 1, 0] * tau[i, 0] + mass_inv[i, 1, 1] * tau[i, 1] + mass_inv[i, 1, 2] * tau[i, 2]
        a2 = mass_inv[i, 2, 0] * tau[i, 0] + mass_inv[i, 2, 1] * tau[i, 1] + mass_inv[i, 2, 2] * tau[i, 2]
        out[i, 0] = qacc[j] - (c * a0 - s * a1)
        out[i, 1] = qacc[j + 1] - (s * a0 + c * a1)
        out[i, 2] = qacc[j + 2] - a2


@numba.njit(inline="always")
def clip(x, lo, hi):
    """np.clip's scalar rule: min(max(x, lo), hi), each keeping its first operand unless the
    other is strictly beyond it (NaN passes)."""
    if x != x:
        return x
    y = x if x > lo else lo
    return y if y < hi else hi


# --- thrusters (usv_mj/actuation.py: ThrustAllocator.allocate, PropellerDynamics.step) ----------
@numba.njit(cache=True)
def allocate(tau, weights, gain, offset, gain_flat, amat, f_min, f_max, tol, wt, cand, out):
    """ThrustAllocator.allocate for one vessel: f (k,) into ``out``; ``wt`` (3,), ``cand`` (P k,) scratch."""
    k = f_min.shape[0]
    for a in range(3):
        wt[a] = tau[a] * weights[a]
    blas_dgemv(NO_TRANS, k, 3, gain.ctypes.data, 3, wt.ctypes.data, out.ctypes.data)  # wt @ gain[0].T
    inside = True
    for i in range(k):
        out[i] = out[i] + offset[0, i]
        inside = inside and (out[i] >= f_min[i] - tol) and (out[i] <= f_max[i] + tol)
    if not inside:
        p = offset.shape[0]
        blas_dgemv(TRANS, 3, p * k, gain_flat.ctypes.data, p * k, wt.ctypes.data, cand.ctypes.data)
        best, best_cost = 0, np.inf
        for q in range(p):
            feasible = True
            for i in range(k):
                cand[q * k + i] = cand[q * k + i] + offset[q, i]
                c = cand[q * k + i]
                feasible = feasible and (c >= f_min[i] - tol) and (c <= f_max[i] + tol)
            if not feasible:
                continue
            cost = 0.0
            for r in range(3):
                res = 0.0
                for i in range(k):
                    res += cand[q * k + i] * amat[r, i]
                res = res - wt[r]
                cost += res * res
            if cost < best_cost:
                best, best_cost = q, cost
        for i in range(k):
            out[i] = cand[best * k + i]
    for i in range(k):
        out[i] = clip(out[i], f_min[i], f_max[i])


@numba.njit(cache=True)
def propeller_step(f_cmd, shaft, f_min, f_max, k_forward, k_reverse, n_max, decay, rate_dt, thrust):
    """PropellerDynamics.step for one vessel (``decay`` = np.exp(-dt / T_n), ``rate_dt`` = rate_limit
    dt, both from numpy): advances ``shaft`` (k,) in place, the thrust T(n) into ``thrust``."""
    for i in range(shaft.shape[0]):
        f = clip(f_cmd[i], f_min[i], f_max[i])
        sign = 1.0 if f > 0 else (-1.0 if f < 0 else 0.0)
        n_cmd = sign * np.sqrt(abs(f) / (k_forward[i] if f >= 0 else k_reverse[i]))
        target = n_cmd + (shaft[i] - n_cmd) * decay[i]
        step = clip(target - shaft[i], -rate_dt[i], rate_dt[i])
        s = clip(shaft[i] + step, -n_max[i], n_max[i])
        shaft[i] = s
        thrust[i] = (k_forward[i] if s >= 0 else k_reverse[i]) * abs(s) * s


# --- sensors (usv_mj/sensors.py: Sensors.measure, n = 1 vessel) ----------------------------------
@numba.njit(cache=True)
def sensor_measure(t, eta, nu, xi, times, samples, clock, bias, white, walk, latency, out):
    """Sensors.measure for one vessel: ``clock`` = [head, t_last (nan: none)] and the ring buffer
    ``times`` (cap,), ``samples`` (cap, 6) and ``bias`` (4,) advance in place; ``xi`` (10,) are its
    normals; the measurement [x, y, psi, u, v, r] goes to ``out`` (6,)."""
    cap = times.shape[0]
    head = (int(clock[0]) + 1) % cap
    clock[0] = head
    times[head] = t
    for a in range(3):
        samples[head, a] = eta[a]
        samples[head, 3 + a] = nu[a]
    dt = 0.0
    if clock[1] == clock[1] and t - clock[1] > 0.0:  # Python's max(0.0, t - t_last)
        dt = t - clock[1]
    clock[1] = t
    root = math.sqrt(dt)
    for a in range(4):
        bias[a] = bias[a] + walk[a] * root * xi[6 + a]
    due_at = t - latency + 1e-12
    due, idx, best = False, 0, -np.inf
    for j in range(cap):  # np.argmax(np.where(due, times, -inf)): the first maximum
        value = times[j] if times[j] <= due_at else -np.inf
        due = due or times[j] <= due_at
        if value > best:
            idx, best = j, value
    if not due:  # np.argmin(np.where(isfinite(times), times, inf)): the first minimum
        idx, best = 0, np.inf
        for j in range(cap):
            value = times[j] if np.isfinite(times[j]) else np.inf
            if value < best:
                idx, best = j, value
    for a in range(6):
        out[a] = samples[idx, a] + white[a] * xi[a]
    for a in range(3):
        out[a] = out[a] + bias[a]
    out[5] = out[5] + bias[3]


# --- current (usv_mj/environment/current.py: Current.step, Current.velocity) ----------------------
@numba.njit(cache=True)
def current_step(state, params, xi):
    """Current.step with dt > 0 of a varying current: ``state`` [dV, dbeta] in place; ``params``
    [V_bar, beta_bar, sigma_V, sigma_b, V_min, V_max, phi, gain] (phi = exp(-dt/T_c) from Python)."""
    phi, gain = params[6], params[7]
    dv = phi * state[0] + params[2] * gain * xi[0]
    state[1] = phi * state[1] + params[3] * gain * xi[1]
    lo, hi = params[4] - params[0], params[5] - params[0]
    dv = dv if not lo > dv else lo       # Python's max(dv, lo - V_bar)
    state[0] = dv if not hi < dv else hi  # Python's min(..., hi - V_bar)


@numba.njit(cache=True)
def current_velocity(state, params, gradient, origin, xy, d, out):
    """Current.velocity at one point ``xy`` (2,) into ``out`` (2,); ``d`` (2,) scratch."""
    v = params[0] + state[0]
    v = v if not params[4] > v else params[4]
    v = v if not params[5] < v else params[5]
    beta = params[1] + state[1]
    d[0], d[1] = xy[0] - origin[0], xy[1] - origin[1]
    blas_dgemv(NO_TRANS, 2, 2, gradient.ctypes.data, 2, d.ctypes.data, out.ctypes.data)  # d @ G.T
    out[0] = v * math.cos(beta) + out[0]
    out[1] = v * math.sin(beta) + out[1]


# --- wind (usv_mj/environment/wind.py: Wind.gust, Wind.force) -------------------------------------
@numba.njit(cache=True)
def wind_gust(t, mode, omega, phase, amplitude, gm, scratch):
    """v_g(t): mode 1 spectral harmonics, 2 Gauss-Markov (value ``gm``), 0 none."""
    if mode == 1:
        for q in range(omega.shape[0]):
            scratch[q] = np.cos(t * omega[q] + phase[q])
        return blas_ddot(omega.shape[0], scratch.ctypes.data, amplitude.ctypes.data)
    if mode == 2:
        return gm
    return 0.0


@numba.njit(cache=True)
def wind_load(psi, u, v, vw0, vw1, coef, out):
    """The wind load on one hull into ``out`` (3,); ``coef`` = [(-rho/2) c_x A_F, (-rho/2) c_y A_L,
    (-rho) c_n A_L L_oa] in wind.py's operation order."""
    c, s = np.cos(psi), np.sin(psi)
    u_rw = u - (c * vw0 + s * vw1)
    v_rw = v - (-s * vw0 + c * vw1)
    speed = np.sqrt(u_rw * u_rw + v_rw * v_rw)
    out[0] = coef[0] * speed * u_rw
    out[1] = coef[1] * speed * v_rw
    out[2] = coef[2] * u_rw * v_rw


# --- waves (usv_mj/environment/waves.py: Waves.force on one vessel) --------------------------------
@numba.njit(cache=True)
def _sinc_j(u):
    """waves._sinc_j of one number."""
    sin, cos = np.sin(u), np.cos(u)
    u2 = u * u
    if abs(u) < 1e-2:
        return 1.0 - u2 * (1.0 / 6.0 - u2 / 120.0), u * (1.0 / 3.0 - u2 * (1.0 / 30.0 - u2 / 840.0))
    return sin / u, (sin - u * cos) / (u * u)


@numba.njit(cache=True)
def wave_force(t, eta, comp, fk, drift, hull, flags, scratch, out):
    """Waves.force for one vessel into ``out`` (3,). ``comp`` (7, K): omega, k, cos theta, sin theta,
    k_x, k_y, phase; ``fk`` (3, K), ``drift`` (K,) the hull's pressure and drift terms; ``hull``
    [L, B, L B, B L^2 / 2, L B^2 / 2]; ``flags`` [first order, drift]; ``scratch`` (5, K):
    :func:`wave_forces` of one vessel."""
    wave_forces(t, eta.reshape(1, 3), np.zeros(1, np.int64), comp, fk, drift, hull, flags,
                scratch.reshape(5, 1, comp.shape[1]), np.empty(1), out.reshape(1, 3))


@numba.njit(cache=True)
def _products(m, K, mat, x, y):
    """y[:m] = mat[:m] @ x as numpy forms an (m, K) @ (K,) product: a dot product for one row,
    BLAS dgemv for more (whose bits differ from m dot products)."""
    if m == 1:
        y[0] = blas_ddot(K, mat.ctypes.data, x.ctypes.data)
    else:
        blas_dgemv(NO_TRANS, m, K, mat.ctypes.data, K, x.ctypes.data, y.ctypes.data)


@numba.njit(cache=True)
def wave_forces(t, eta, rows, comp, fk, drift, hull, flags, mats, y, out):
    """Waves.force of m vessels with one hull (``eta[rows]``) into ``out[:m]`` (m, 3), the group's
    (m, K) @ (K,) products as numpy forms them (:func:`_products`). ``comp`` (7, K): omega, k, cos
    theta, sin theta, k_x, k_y, phase; ``fk`` (3, K), ``drift`` (K,) the hull's pressure and drift
    terms; ``hull`` [L, B, L B, B L^2 / 2, L B^2 / 2]; ``flags`` [first order, drift]; ``mats``
    (5, >= m, K) scratch (cos and sin of the relative headings, the three products' rows), ``y``
    (>= m,)."""
    m, K = rows.shape[0], comp.shape[1]
    cb, sb, a, b, c = mats[0], mats[1], mats[2], mats[3], mats[4]
    for r in range(m):
        cpsi, spsi = np.cos(eta[rows[r], 2]), np.sin(eta[rows[r], 2])
        for q in range(K):
            cb[r, q] = comp[2, q] * cpsi + comp[3, q] * spsi
            sb[r, q] = comp[3, q] * cpsi - comp[2, q] * spsi
        out[r, 0] = out[r, 1] = out[r, 2] = 0.0  # Waves._force: out = zeros, += the first order, += the drift
    if flags[0]:
        for r in range(m):
            x, yy = eta[rows[r], 0], eta[rows[r], 1]
            for q in range(K):
                phase = comp[0, q] * t - x * comp[4, q] - yy * comp[5, q] + comp[6, q]
                sin_c, cos_c = np.sin(phase), np.cos(phase)
                s_l, j_l = _sinc_j(comp[1, q] * cb[r, q] * (0.5 * hull[0]))
                s_b, j_b = _sinc_j(comp[1, q] * sb[r, q] * (0.5 * hull[1]))
                area = hull[2] * s_l * s_b * sin_c
                a[r, q] = cb[r, q] * area
                b[r, q] = sb[r, q] * area
                c[r, q] = cos_c * (hull[3] * sb[r, q] * s_b * j_l - hull[4] * cb[r, q] * s_l * j_b)
        for col in range(3):  # -(cb area) @ fk[0], -(sb area) @ fk[1]: the negated products, exactly
            _products(m, K, a if col == 0 else (b if col == 1 else c), fk[col], y)
            for r in range(m):
                out[r, col] = 0.0 + (y[r] if col == 2 else -y[r])
    if flags[1]:
        for r in range(m):
            for q in range(K):
                a[r, q] = cb[r, q] * abs(cb[r, q])
                b[r, q] = sb[r, q] * abs(sb[r, q])
        for col in range(2):
            _products(m, K, a if col == 0 else b, drift, y)
            for r in range(m):
                out[r, col] = out[r, col] + y[r] * (hull[1] if col == 0 else hull[0])
