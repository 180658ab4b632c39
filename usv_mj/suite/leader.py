"""The formation leader's control period compiled: :meth:`usv_mj.suite.formation.Formation.before_step`'s
leader part in one call instead of ~35 us of Python.

In order, as the Python reads it: the leader's state (``Physics.fleet_state``), its applied force
B ctrl (``Physics.tau``, OpenBLAS's dgemv as numpy's matmul calls it: only with ``BLAS_OK``), the
FT-DO update (its own kernel, :func:`usv_mj.observers.ftdo.ftdo_kernel`), the circle reference at
the physics clock (``guidance.Circle.sample(t)`` operation for operation), the FTFISM law
(:func:`usv_mj.controllers.ftfism.ftfism_step`) and the least-squares allocation to the
thrusters (:func:`usv_mj.suite.kernels.allocated_thrust`). The observer's and controller's state
arrays are theirs (``kernel_spec``), so Python and compiled periods may be interleaved.
tests/test_suite_fast.py compares the task against the Python formulation bit for bit.
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj import guidance
from usv_mj.controllers.ftfism import ftfism_step
from usv_mj.fastloop import read_state
from usv_mj.observers.ftdo import ftdo_kernel
import usv_mj.suite.kernels as kernels


@numba.njit(cache=True)
def circle_row(t, radius, speed, phase, cx, cy, out):
    """``guidance.Circle(radius, speed, (cx, cy), phase).sample(t)`` into ``out`` (3, 3)."""
    a, w = radius, speed / radius
    th = phase + w * t
    c, s = np.cos(th), np.sin(th)
    psi = th + np.sign(w) * np.pi / 2
    out[0, 0], out[0, 1], out[0, 2] = cx + a * c, cy + a * s, psi
    out[1, 0], out[1, 1], out[1, 2] = -a * w * s, a * w * c, w
    out[2, 0], out[2, 1], out[2, 2] = -a * w * w * c, -a * w * w * s, 0.0


@numba.njit(cache=True)
def leader_step(t, qpos, qvel, ctrl, dof, bmat, ctrl_index, scratch, eta, nu, circle, ref,  # noqa: PLR0913
                obs_dt, g, mass_inv, cs, cs_prev, phi, phi_e, phi_e_hat, z_hat, delta_hat,
                ctl_dt, tau, p, mass, integral, s_out, integral_prev,
                weights, gain, offset, gain_flat, amat, tol, wt, cand, f, a_index, lo, hi):
    """One leader period: state, B ctrl, FT-DO (its kernel_spec state, Delta_hat into
    ``delta_hat``), reference ``ref`` (1, 3, 3) from ``circle`` = [radius, speed, phase, cx, cy],
    FTFISM (its state) into ``tau`` (1, 3), allocation into ``ctrl`` (the arguments of
    :meth:`usv_mj.suite.usv.Physics.allocation_arrays`). Flat arguments: numba types a tuple
    argument in Python (~several us)."""
    read_state(qpos, qvel, dof, eta, nu)
    applied = kernels.applied_tau(bmat, ctrl, ctrl_index, scratch)
    ftdo_kernel(eta, nu, applied, obs_dt, delta_hat, g, mass_inv, cs, cs_prev, phi, phi_e, phi_e_hat, z_hat,
                delta_hat)
    circle_row(t, circle[0], circle[1], circle[2], circle[3], circle[4], ref[0])
    ftfism_step(eta, nu, ref, delta_hat, ctl_dt, tau, p, mass, integral, s_out, integral_prev)
    kernels.allocated_thrust(tau[0], weights, gain, offset, gain_flat, amat, tol, wt, cand, f, ctrl, a_index, lo, hi)


def bind(task, physics):
    """(the arguments of :func:`leader_step` after ``t``) for ``task``'s leader ``usv0`` on
    ``physics``, or None when a part is not the compiled one (another observer, law or
    reference; no known BLAS; an observer or law that needed converted inputs)."""
    observer, controller, reference = task.leader_observer, task.leader_controller, task.leader_reference
    if (not kernels.BLAS_OK or type(reference) is not guidance.Circle or observer._convert or controller._convert
            or getattr(observer, "kernel_spec", None) is None or observer.kernel_spec()[0] is not ftdo_kernel
            or getattr(controller, "kernel_spec", None) is None or controller.kernel_spec()[0] is not ftfism_step
            or observer.dt != controller.dt or observer.delta_hat.shape != (1, 3)):
        return None
    data, dof = physics.data, physics.fleet_dof(["usv0"])
    bmat = np.ascontiguousarray(physics.thruster_matrix("usv0")[None], dtype=float)
    circle = np.array([reference.radius, reference.speed, reference.phase, *reference.center], dtype=float)
    return (data.qpos, data.qvel, data.ctrl, dof, bmat, physics.agent_arrays(["usv0"])[1], np.empty(bmat.shape[2]),
            np.empty((1, 3)), np.empty((1, 3)), circle, np.empty((1, 3, 3)), float(observer.dt),
            *observer.kernel_spec()[1], float(controller.dt), controller._tau, *controller.kernel_spec()[1],
            *physics.allocation_arrays("usv0"))
