"""The simulation loop's control periods between two log instants, compiled.

``Simulation.run`` does everything at a log instant in Python (measure, control, log, check),
then hands the next ``log_every - 1`` control periods to :func:`control_block`, which repeats
exactly what ``Simulation.step_control`` does for the common case -- one group of vessels with
generalized-force actuators, references from the precomputed table, no sensors, no sampled
wind/wave/current models -- by calling the same numba kernels of the observer and the controller
(their ``kernel_spec()``) and MuJoCo's own ``mj_step`` (an external symbol, usv_mj/fastloop_kernels.py). No Python runs between
log instants, so a 1 ms loop costs the physics plus a few microseconds. The trajectory is
bit-identical to the Python loop's (``tests/test_fastloop.py``).

A block returns early after any physics step that leaves a contact, so that the Python side can
record the contact event at the same instant as the Python loop would.

Chattering is measured here, at the control rate: :func:`accumulate_tv` adds |tau_k - tau_k-1|
per vessel and axis, for the applied tau = B ctrl held over period k and for the commanded tau,
at every control period of both loops (``tv`` below; the Python loop calls the same kernel).
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.coupling import _OFFSETS, _f64, _i64
from usv_mj.fastloop_contacts import _i32, contacts_changed
from usv_mj.fastloop_kernels import mj_step as _mj_step
_OFF_QPOS, _OFF_QVEL, _OFF_CTRL, _OFF_TIME, _OFF_NCON = (
    _OFFSETS[k] for k in ("qpos", "qvel", "ctrl", "time", "ncon"))


@numba.njit(cache=True)
def read_state(qpos, qvel, dof, eta, nu):
    """eta = qpos[dof:dof+3], nu = R(psi)^T qvel[dof:dof+3] for every vessel (in place)."""
    for i in range(dof.shape[0]):
        j = dof[i]
        c, s = np.cos(qpos[j + 2]), np.sin(qpos[j + 2])
        eta[i, 0], eta[i, 1], eta[i, 2] = qpos[j], qpos[j + 1], qpos[j + 2]
        nu[i, 0] = c * qvel[j] + s * qvel[j + 1]
        nu[i, 1] = -s * qvel[j] + c * qvel[j + 1]
        nu[i, 2] = qvel[j + 2]


@numba.njit(cache=True)
def applied_tau(bmat, ctrl, actuator_ids, out):
    """tau = B ctrl per vessel (in place): the body-frame wrench the actuators apply."""
    for i in range(bmat.shape[0]):
        for r in range(3):
            acc = 0.0
            for a in range(bmat.shape[2]):
                acc += bmat[i, r, a] * ctrl[actuator_ids[i, a]]
            out[i, r] = acc


@numba.njit(cache=True)
def accumulate_tv(tv, held, cmd, first):
    """Total variation at one control period, in place. ``tv`` (4, n, 3): [0] sum |held_k -
    held_k-1| (applied tau), [1] sum |cmd_k - cmd_k-1| (commanded), [2], [3] the previous held and
    commanded tau; ``first`` (the run's first period) only stores them."""
    for i in range(held.shape[0]):
        for a in range(3):
            if not first:
                tv[0, i, a] += abs(held[i, a] - tv[2, i, a])
                tv[1, i, a] += abs(cmd[i, a] - tv[3, i, a])
            tv[2, i, a] = held[i, a]
            tv[3, i, a] = cmd[i, a]


def control_block(model_addr, data_addr, periods, substeps, step_first, dt, dof, bmat, ctrl_index,
                  ref_table, ref_row, obs_kernel, obs_state, ctl_kernel, ctl_state, *rest):
    """:func:`control_loop`, specialized to the kernel pair and cached on disk
    (usv_mj/fastloop_cache.py) when the kernels are importable, else compiled in-process."""
    from usv_mj.fastloop_cache import specialized  # noqa: PLC0415
    loop = specialized(control_loop, obs_kernel, ctl_kernel)
    head = (model_addr, data_addr, periods, substeps, step_first, dt, dof, bmat, ctrl_index, ref_table, ref_row)
    if loop is None:
        return control_loop(*head, obs_kernel, obs_state, ctl_kernel, ctl_state, *rest)
    return loop(*head, obs_state, ctl_state, *rest)


@numba.njit
def control_loop(model_addr, data_addr, periods, substeps, step_first, dt, dof, bmat, ctrl_index,
                 ref_table, ref_row, obs_kernel, obs_state, ctl_kernel, ctl_state,
                 eta, nu, tau_applied, delta_hat, tau, held, tv, con):
    """Run up to ``periods`` control periods; return how many completed.

    A period is: [control step] then ``substeps`` mj_step calls. With ``step_first`` the first
    period's control step was already done by the caller (at a log instant) and is skipped.
    ``ref_table[ref_row + j]`` is the reference of period j. Stops early, after the physics of a
    period, if the touching pairs changed (usv_mj/fastloop_contacts.py on ``con``; the caller records
    them, then calls again). ``held`` (n, 3)
    is scratch for B ctrl; ``tv`` accumulates the total variation (:func:`accumulate_tv`).
    """
    ptrs = _i64(data_addr, _OFF_TIME // 8 + 4096)
    big = 1 << 30
    qpos = _f64(ptrs[_OFF_QPOS // 8], big)
    qvel = _f64(ptrs[_OFF_QVEL // 8], big)
    ctrl = _f64(ptrs[_OFF_CTRL // 8], big)
    ncon = _i32(data_addr + _OFF_NCON, 1)
    n = dof.shape[0]
    for j in range(periods):
        if j > 0 or not step_first:
            read_state(qpos, qvel, dof, eta, nu)
            applied_tau(bmat, ctrl, ctrl_index, tau_applied)
            obs_kernel(eta, nu, tau_applied, dt, delta_hat, *obs_state)
            ctl_kernel(eta, nu, ref_table[ref_row + j], delta_hat, dt, tau, *ctl_state)
            for i in range(n):
                for a in range(3):
                    ctrl[ctrl_index[i, a]] = tau[i, a]
            applied_tau(bmat, ctrl, ctrl_index, held)
            accumulate_tv(tv, held, tau, False)
        for _ in range(substeps):
            _mj_step(model_addr, data_addr)
        if (ncon[0] > 0 or con[3][0] > 0) and contacts_changed(con, ncon[0]):
            return j + 1
    return periods
