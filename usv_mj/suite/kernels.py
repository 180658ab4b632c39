"""Compiled twins of :class:`usv_mj.suite.common.VesselTask`'s per-step numpy: the action map,
the base observation and the tracking reward, operation for operation (the same bits; tests
tests/test_suite_fast.py compare them with the numpy formulation over every task).

As in :mod:`usv_mj.fastloop_kernels`: elementwise numpy (sin, cos, sqrt, remainder, clip, where)
gives the bits of the scalar operations numba compiles; ``np.exp`` may not (numpy has its own
SIMD exp on some CPUs), so the reward's exponentials are taken by the caller in numpy, between
:func:`reward_terms` and :func:`reward_combine`. A numpy sum of fewer than 8 numbers
(``np.add.reduce``, behind ``mean``) is the sequential sum from 0.0, which :func:`_sum` repeats;
longer sums are not (numpy sums pairwise in 8 lanes): the task keeps numpy for them.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import literal_unroll

from usv_mj.fastloop import read_state
from usv_mj.fastloop_contacts import _i32
from usv_mj.fastloop_kernels import BLAS_OK, NO_TRANS, allocate, blas_dgemv, mj_step, mj_step1, mj_step2
from usv_mj.observers.ftdo import ftdo_kernel

SUM_MAX = 7  # longest sum :func:`_sum` repeats bit for bit
# The three paths of dm_control 1.0.52's Physics.step: not legacy_step (mj_step nstep times); legacy
# with RK4 (mj_step nstep times, then mj_step1); legacy otherwise (mj_step2, mj_step nstep - 1 times, mj_step1).
PLAIN, LEGACY_RK4, LEGACY = 0, 1, 2
_TWO_PI = 2 * np.pi


@numba.njit(cache=True, inline="always")
def _wrap(a):
    return (a + np.pi) % _TWO_PI - np.pi  # common.wrap


@numba.njit(cache=True, inline="always")
def _sum(x, n):
    total = 0.0
    for i in range(n):
        total += x[i]
    return total


@numba.njit(inline="always")
def _thrust(a, lo, hi):
    """A normalized command a clipped to [-1, 1], mapped to ctrl: a hi for a >= 0 else -a lo."""
    if a < -1.0:
        a = -1.0
    elif a > 1.0:
        a = 1.0
    return a * hi if a >= 0 else -a * lo


@numba.njit(cache=True)
def set_thrust(action, ctrl, ctrl_index, lo, hi):
    """Physics.set_normalized_thrusts: ctrl = a hi for a >= 0 else -a lo, a = clip(action, -1, 1)."""
    for j in range(ctrl_index.shape[0]):
        ctrl[ctrl_index[j]] = _thrust(action[j], lo[j], hi[j])


@numba.njit(cache=True)
def applied_tau(bmat, ctrl, ctrl_index, scratch):
    """np.stack of Physics.tau (B ctrl) per vessel: (n, 3), ``bmat`` (n, 3, k) C-contiguous, the
    product by OpenBLAS's dgemv as numpy's matmul calls it (only with BLAS_OK); ``scratch`` (k,)."""
    n, k = bmat.shape[0], bmat.shape[2]
    out = np.empty((n, 3))
    for i in range(n):
        for a in range(k):
            scratch[a] = ctrl[ctrl_index[i * k + a]]
        blas_dgemv(NO_TRANS, 3, k, bmat[i].ctypes.data, k, scratch.ctypes.data, out[i].ctypes.data)
    return out


@numba.njit(cache=True)
def observe(qpos, qvel, dof, rows, row, ahead, error, nu, heading, ref_vel, preview):
    """VesselTask.get_observation's base keys into error (n, 3), velocity ``nu`` (n, 3), heading
    (n, 2), reference_velocity (n, 3), preview (n, len(ahead) - 1, 3) (allocated by the caller:
    numba boxes a returned array in ~1 us) of the vessels at qpos/qvel addresses ``dof``,
    against reference rows ``rows[row + ahead[p]]`` (each (n, 3, 3))."""
    for i in range(dof.shape[0]):
        j = dof[i]
        x, y, psi = qpos[j], qpos[j + 1], qpos[j + 2]
        c, s = np.cos(psi), np.sin(psi)
        nu[i, 0] = c * qvel[j] + s * qvel[j + 1]  # usv_mj.fastloop.read_state
        nu[i, 1] = -s * qvel[j] + c * qvel[j + 1]
        nu[i, 2] = qvel[j + 2]
        heading[i, 0], heading[i, 1] = s, c
        for p in range(ahead.shape[0]):
            eta_d = rows[row + ahead[p], i, 0]
            d0, d1, d2 = eta_d[0] - x, eta_d[1] - y, eta_d[2] - psi
            out = error[i] if p == 0 else preview[i, p - 1]
            out[0] = c * d0 + s * d1
            out[1] = -s * d0 + c * d1
            out[2] = _wrap(d2)
        v = rows[row + ahead[0], i, 1]
        ref_vel[i, 0] = c * v[0] + s * v[1]
        ref_vel[i, 1] = -s * v[0] + c * v[1]
        ref_vel[i, 2] = v[2]


@numba.njit(cache=True)
def reward_terms(qpos, qpos_index, rows, row, ctrl, ctrl_index, scale, pose_scale, x, g):
    """The tracking reward up to its exponentials against eta_d = ``rows[row, i, 0]``: x (2n,) =
    [distance, 2 |heading error|] and the gaussian's exponents g (2n,) in place; returns
    small_control, the mean over thrusters of 1 - a^2 (|a| < 1, else 0; numpy's sum of fewer than 8)."""
    n = qpos_index.shape[0] // 3
    for i in range(n):
        ref = rows[row, i, 0]
        d0 = qpos[qpos_index[3 * i]] - ref[0]
        d1 = qpos[qpos_index[3 * i + 1]] - ref[1]
        d2 = qpos[qpos_index[3 * i + 2]] - ref[2]
        x[i] = math.sqrt(d0 * d0 + d1 * d1)
        x[n + i] = 2.0 * abs(_wrap(d2))
    for i in range(2 * n):
        q = (0.0 - x[i] if x[i] < 0.0 else x[i] - 0.1) * pose_scale
        g[i] = -0.5 * (q * q)
    k = ctrl_index.shape[0]
    total = 0.0
    for j in range(k):
        a = ctrl[ctrl_index[j]] / scale[j]
        total += 1.0 - a * a if abs(a) < 1.0 else 0.0
    return total / k


@numba.njit(cache=True)
def observe_reward(qpos, qvel, dof, rows, row, ahead, error, nu, heading, ref_vel, preview, qpos_index, ctrl, ctrl_index,
                   scale, pose_scale, x, g):
    """:func:`observe`, then :func:`reward_terms` against ``rows[row + ahead[0]]`` (one call for
    VesselTask.reward_and_observation): returns small_control."""
    observe(qpos, qvel, dof, rows, row, ahead, error, nu, heading, ref_vel, preview)
    return reward_terms(qpos, qpos_index, rows, row + ahead[0], ctrl, ctrl_index, scale, pose_scale, x, g)


@numba.njit(cache=True)
def reward_combine(x, gaussian, small_control):
    """The mean over agents of the rewards from :func:`reward_terms`' ``x``, ``small_control`` and
    its exponents' ``gaussian`` = np.exp: position * (3 + heading) / 4 * (4 + small_control) / 5,
    a pose term 1 within its bounds (0 <= x <= 0.1), else its gaussian (np.mean: n < 8 agents)."""
    n = x.shape[0] // 2
    pose = np.empty(2 * n)
    for i in range(2 * n):
        pose[i] = 1.0 if 0.0 <= x[i] and x[i] <= 0.1 else gaussian[i]
    out = np.empty(n)
    for i in range(n):
        out[i] = pose[i] * (3.0 + pose[n + i]) / 4.0 * (4.0 + small_control) / 5.0
    return _sum(out, n) / n


@numba.njit(cache=True)
def allocated_thrust(tau, weights, gain, offset, gain_flat, amat, tol, wt, cand, f, ctrl, ctrl_index, lo, hi):
    """Physics.set_normalized_thrust(v, normalized_thrust(physics, v, tau)): the allocation
    (:func:`usv_mj.fastloop_kernels.allocate`, bounds lo, hi the ctrlrange), normalized, clipped
    and mapped back to ctrl."""
    allocate(tau, weights, gain, offset, gain_flat, amat, lo, hi, tol, wt, cand, f)
    for j in range(f.shape[0]):
        ctrl[ctrl_index[j]] = _thrust(f[j] / hi[j] if f[j] >= 0 else -f[j] / lo[j], lo[j], hi[j])


@numba.njit(cache=True)
def body_errors(qpos, qpos_index, samples, columns):
    """common.body_errors(eta_i, samples)[..., :columns] for each vessel i (qpos addresses
    ``qpos_index[3 i: 3 i + 3]``): (n, m, columns) from ``samples`` (m, 2 or 3); the heading
    column (2) wraps psi_d - psi."""
    n, m = qpos_index.shape[0] // 3, samples.shape[0]
    out = np.empty((n, m, columns))
    for i in range(n):
        x, y, psi = qpos[qpos_index[3 * i]], qpos[qpos_index[3 * i + 1]], qpos[qpos_index[3 * i + 2]]
        c, s = np.cos(psi), np.sin(psi)
        for p in range(m):
            d0, d1 = samples[p, 0] - x, samples[p, 1] - y
            out[i, p, 0] = c * d0 + s * d1
            out[i, p, 1] = -s * d0 + c * d1
            if columns > 2:
                out[i, p, 2] = _wrap(samples[p, 2] - psi)
    return out


@numba.njit(cache=True)
def nearest_leg(points, angle, length, x, y):
    """usv_mj.suite.path.nearest_leg: (leg, x_e, y_e) of the leg nearest (x, y), the projection
    clipped to each leg (los.path_errors per leg; the first of equal distances)."""
    best, best_distance, best_x, best_y = 0, np.inf, 0.0, 0.0
    for k in range(length.shape[0]):
        dx, dy = x - points[k, 0], y - points[k, 1]
        c, s = np.cos(angle[k]), np.sin(angle[k])
        x_e, y_e = dx * c + dy * s, -dx * s + dy * c
        along = x_e if not 0.0 > x_e else 0.0  # Python's max(x_e, 0.0)
        along = along if not length[k] < along else length[k]  # min(..., length)
        distance = np.hypot(along - x_e, y_e)
        if distance < best_distance or k == 0:
            best, best_distance, best_x, best_y = k, distance, x_e, y_e
    return best, best_x, best_y


@numba.njit(cache=True)
def path_observe(qpos, j, points, angle, length, start, centres, path_out, obstacle_out):
    """PathFollowing's ``path`` row [y_e, wrap(pi_p - psi), distance left] into ``path_out`` (1, 3)
    and, with ``centres`` (m, 2), the nearest centre in the body frame into ``obstacle_out``
    (1, 2) (body_errors, then the first of the smallest np.hypot), of the vessel at qpos ``j``."""
    x, y, psi = qpos[j], qpos[j + 1], qpos[j + 2]
    k, x_e, y_e = nearest_leg(points, angle, length, x, y)
    path_out[0, 0] = y_e
    path_out[0, 1] = _wrap(angle[k] - psi)
    path_out[0, 2] = start[start.shape[0] - 1] - start[k] - x_e
    c, s = np.cos(psi), np.sin(psi)
    best = np.inf
    for p in range(centres.shape[0]):
        d0, d1 = centres[p, 0] - x, centres[p, 1] - y
        e0, e1 = c * d0 + s * d1, -s * d0 + c * d1
        distance = np.hypot(e0, e1)
        if p == 0 or distance < best:
            best, obstacle_out[0, 0], obstacle_out[0, 1] = distance, e0, e1


@numba.njit(cache=True)
def _tolerance_exponent(x, upper, margin, pose_scale, two):
    """common.gaussian_tolerance(x, upper, margin) up to its np.exp: (inside the bounds, the
    exponent -0.5 q ** 2 with numpy's scalar power: libm's pow, ``two`` = 2.0 at run time)."""
    if 0.0 <= x and x <= upper:
        return True, 0.0
    q = (0.0 - x if x < 0.0 else x - upper) / margin * pose_scale
    return False, -0.5 * q ** two


@numba.njit(cache=True)
def path_reward_terms(qpos, qvel, j, points, angle, length, speed, pose_scale, two):
    """PathFollowing.get_reward's tolerances up to their np.exp: (inside, exponent) of |y_e|
    (bounds 0.1 m, margin 1 m) and of |u - speed| (0.05 m/s, 0.3 m/s), the vessel at qpos ``j``."""
    psi = qpos[j + 2]
    _, _, y_e = nearest_leg(points, angle, length, qpos[j], qpos[j + 1])
    u = np.cos(psi) * qvel[j] + np.sin(psi) * qvel[j + 1]  # usv_mj.fastloop.read_state
    track_in, track = _tolerance_exponent(abs(y_e), 0.1, 1.0, pose_scale, two)
    speed_in, speed_e = _tolerance_exponent(abs(u - speed), 0.05, 0.3, pose_scale, two)
    return track_in, track, speed_in, speed_e


@numba.njit(cache=True)
def waypoint_observe(qpos, qpos_index, t, times, points, waypoint, time_to):
    """Waypoints' ``waypoint`` (1, 2), the next waypoint k (the first time after ``t``, else the
    last) in the body frame (body_errors), and ``time_to_waypoint`` (1, 1), Python's
    max(times[k] - t, 0.0), of the vessel at qpos addresses ``qpos_index``."""
    k = times.shape[0] - 1
    for i in range(times.shape[0]):  # bisect.bisect_right
        if t < times[i]:
            k = i
            break
    x, y, psi = qpos[qpos_index[0]], qpos[qpos_index[1]], qpos[qpos_index[2]]
    c, s = np.cos(psi), np.sin(psi)
    d0, d1 = points[k, 0] - x, points[k, 1] - y
    waypoint[0, 0] = c * d0 + s * d1
    waypoint[0, 1] = -s * d0 + c * d1
    left = times[k] - t
    time_to[0, 0] = 0.0 if 0.0 > left else left


@numba.njit(cache=True)
def estimate(qpos, qvel, dof, eta, nu, tau, dt, g, mass_inv, cs, cs_prev, phi, phi_e, phi_e_hat, z_hat, delta_hat):
    """VesselTask.after_step's FT-DO update: the agents' state (Physics.fleet_state's reader) into
    ``eta``, ``nu``, then the observer's own kernel on its ``kernel_spec`` state with the force
    ``tau`` (n, 3) held over the step."""
    read_state(qpos, qvel, dof, eta, nu)
    ftdo_kernel(eta, nu, tau, dt, delta_hat, g, mass_inv, cs, cs_prev, phi, phi_e, phi_e_hat, z_hat, delta_hat)


@numba.njit(cache=True)
def path_step(qpos, qvel, dof, rows, row, ahead, error, nu, heading, ref_vel, preview, points, angle, length, start,
              centres, path_out, obstacle_out, speed, pose_scale, two):
    """PathFollowing.reward_and_observation in one call: :func:`observe`, :func:`path_observe`
    and :func:`path_reward_terms` (returned) of the vessel at qpos/qvel ``dof[0]``."""
    observe(qpos, qvel, dof, rows, row, ahead, error, nu, heading, ref_vel, preview)
    path_observe(qpos, dof[0], points, angle, length, start, centres, path_out, obstacle_out)
    return path_reward_terms(qpos, qvel, dof[0], points, angle, length, speed, pose_scale, two)


@numba.njit(cache=True)
def waypoint_step(qpos, qvel, dof, rows, row, ahead, error, nu, heading, ref_vel, preview, qpos_index, ctrl, ctrl_index,
                  scale, pose_scale, x, g, t, times, points, waypoint, time_to):
    """Waypoints.reward_and_observation in one call: :func:`observe_reward` (returned) and
    :func:`waypoint_observe`."""
    small_control = observe_reward(qpos, qvel, dof, rows, row, ahead, error, nu, heading, ref_vel, preview, qpos_index,
                                   ctrl, ctrl_index, scale, pose_scale, x, g)
    waypoint_observe(qpos, qpos_index, t, times, points, waypoint, time_to)
    return small_control


@numba.njit(inline="always")
def _steps(model, data, nstep, path):
    """dm_control's Physics.step without its invalid-state check: the same MuJoCo calls, in order."""
    count = nstep
    if path == LEGACY:
        mj_step2(model, data)
        count = nstep - 1
    for _ in range(count):
        mj_step(model, data)
    if path != PLAIN:
        mj_step1(model, data)


@numba.njit(inline="always")
def _checked_steps(model, data, nstep, path, number, before) -> bool:
    """:func:`_steps` between dm_control's invalid-state check: ``before`` takes the warning counts
    ``number``; the result is whether a count rose."""
    for w in range(number.shape[0]):
        before[w] = number[w]
    _steps(model, data, nstep, path)
    rose = False
    for w in range(number.shape[0]):
        rose |= number[w] > before[w]
    return rose


@numba.njit(cache=True, nogil=True)
def physics_step(model, data, nstep, path, number, before) -> bool:
    """``Physics.step(nstep)`` of dm_control 1.0.52 on an MjModel's and an MjData's addresses,
    in one call without the GIL: ``before`` (its ``_warnings_before``) takes the warning counts
    ``number`` (``data.warning.number``), the model is stepped by ``path`` (:data:`PLAIN`,
    :data:`LEGACY_RK4`, :data:`LEGACY`), and the result is whether a count rose (dm_control's
    invalid-state check, whose error the caller raises)."""
    return _checked_steps(model, data, nstep, path, number, before)


@numba.njit(cache=True, nogil=True)
def physics_steps(models, datas, nsteps, paths, numbers, stride, before, rose):
    """:func:`physics_step` of K physics in turn, in one call without the GIL: ``models``,
    ``datas``, ``nsteps``, ``paths``, ``numbers`` (the address of each ``data.warning.number``, whose
    consecutive counts are ``stride`` int32 apart) (K,); ``before`` (K, warnings) and ``rose``
    (K,) are written."""
    n = before.shape[1]
    for k in range(models.shape[0]):
        number = _i32(numbers[k], (n - 1) * stride + 1)[::stride]
        rose[k] = _checked_steps(models[k], datas[k], nsteps[k], paths[k], number, before[k])


_F32_MAX = float(np.finfo(np.float32).max)


@numba.njit(cache=True)
def flatten_f32(arrays, size):
    """The gym adapter's observation: the ``arrays`` (a tuple, in key order) raveled into one
    float32 vector of ``size``, each value taken as a float64, clipped to +-float32's largest and
    rounded to float32: ``np.clip(np.concatenate([np.asarray(a, np.float64).ravel() ...]),
    -max, max).astype(np.float32)`` value for value (NaN stays NaN; tests/test_rl_adapters.py)."""
    total = 0
    for a in literal_unroll(arrays):
        total += a.size
    if total != size:
        raise ValueError("the observation's values do not fill the observation space")
    out = np.empty(size, np.float32)
    i = 0
    for a in literal_unroll(arrays):
        flat = a.ravel()
        for j in range(flat.size):
            x = np.float64(flat[j])
            if x > _F32_MAX:
                x = _F32_MAX
            elif x < -_F32_MAX:
                x = -_F32_MAX
            out[i] = x
            i += 1
    return out
