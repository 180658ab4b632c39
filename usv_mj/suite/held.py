"""The suite's held inputs compiled: :meth:`usv_mj.environment.Environment.update` for a task's
current, wind and waves, by the numba twins of :mod:`usv_mj.fastloop_kernels` (the same bits).

A task's models act on every vessel and are redrawn at each episode start; :func:`held_fields`
packs them into arrays after that (None when a model is of a kind or state the kernels do not
cover: a varying current or a Gauss-Markov gust, which draw random numbers, a hull set per
vessel; the task then runs :class:`usv_mj.environment.Environment` itself). The Python
``Environment.update`` costs ~100 us a control step with wind and waves, the compiled one a few.
tests/test_suite_fast.py compares the two bit for bit over whole episodes.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from usv_mj.environment.current import Current
from usv_mj.environment.waves import Waves
from usv_mj.environment.wind import Wind
from usv_mj.fastloop import read_state
from usv_mj.fastloop_kernels import BLAS_OK, current_velocity, wave_force, wind_gust, wind_load

_I = np.int64


@numba.njit(cache=True)
def update(t, qpos, qvel, dof, current, external, eta, nu, cur_on, cstate, cparams, gradient, origin, cscratch, vel,
           order, mode, omega, phase, amplitude, wparams, coef, wscratch, comp, fk, drift, hull, flags, vscratch, force):
    """Environment.update of a constant current, then the wind and the waves in ``order`` (1 wind,
    2 waves; [0]: no force) on every vessel, into ``current`` (n, 2) and ``external`` (n, 3); the
    state (``eta``, ``nu`` scratch) read as Physics.fleet_state reads it (addresses ``dof``)."""
    read_state(qpos, qvel, dof, eta, nu)
    if cur_on:
        current[:] = 0.0
        for i in range(eta.shape[0]):
            current_velocity(cstate, cparams, gradient, origin, eta[i, :2], cscratch, vel)
            current[i, 0] = current[i, 0] + vel[0]
            current[i, 1] = current[i, 1] + vel[1]
    if order[0] == 0:
        return
    external[:] = 0.0
    for slot in range(order.shape[0]):
        if order[slot] == 1:
            v = wparams[2] + wind_gust(t, mode, omega, phase, amplitude, 0.0, wscratch)
            vw0, vw1 = v * wparams[3], v * wparams[4]
            for i in range(eta.shape[0]):
                wind_load(eta[i, 2], nu[i, 0], nu[i, 1], vw0, vw1, coef, force)
                for a in range(3):
                    external[i, a] = external[i, a] + force[a]
        else:
            for i in range(eta.shape[0]):
                wave_force(t, eta[i], comp, fk, drift, hull, flags, vscratch, force)
                for a in range(3):
                    external[i, a] = external[i, a] + force[a]


@numba.njit(cache=True)
def update_current(t, qpos, qvel, dof, current, eta, nu, cstate, cparams, gradient, origin, cscratch, vel):
    """:func:`update` of a constant current alone (no wind, no waves: ``order`` [0]), with its
    dozen arguments instead of thirty (numba unboxes each at every call)."""
    read_state(qpos, qvel, dof, eta, nu)
    current[:] = 0.0
    for i in range(eta.shape[0]):
        current_velocity(cstate, cparams, gradient, origin, eta[i, :2], cscratch, vel)
        current[i, 0] = current[i, 0] + vel[0]
        current[i, 1] = current[i, 1] + vel[1]


def bind(qpos, qvel, dof, current, external, fields):
    """(current alone, the kernel's arguments after ``t``) of one held-input update with the packed
    ``fields`` (:func:`held_fields`): for :func:`update_current` when they hold a current alone,
    else for :func:`update` (the caller looks the kernel up in this module at each call)."""
    eta, nu, cur_on, *cur = fields[:9]
    order = fields[9]
    if cur_on and order[0] == 0:
        return True, (qpos, qvel, dof, current, eta, nu, *cur)
    return False, (qpos, qvel, dof, current, external, *fields)


def _empty(*shape):
    return np.zeros(shape)


def _current(models):
    if not models:
        return (False, _empty(2), _empty(8), _empty(2, 2), _empty(2), _empty(2), _empty(2))
    model = models[0]
    p = model.params
    if type(model) is not Current or p.varying:
        return None
    params = np.array([p.speed, p.direction, p.speed_sigma, p.direction_sigma, *p.speed_limits, 0.0, 0.0])
    state = np.array([model._dv, model._db])
    return (True, state, params, np.ascontiguousarray(p.gradient, dtype=float),
            np.ascontiguousarray(p.origin, dtype=float), _empty(2), _empty(2))


def _wind(models):
    if not models:
        return (0, _empty(1), _empty(1), _empty(1), _empty(5), _empty(3), _empty(1))
    w = models[0]
    mode = 1 if w.gusts in ("harris", "norsok") else (-1 if w.gusts == "gauss_markov" else 0)
    if type(w) is not Wind or mode < 0 or w._hull_rows[0] is not None:
        return None
    h = w.hulls[0]
    coef = np.array([-(0.5 * h.rho_air) * h.c_x * h.A_F, -(0.5 * h.rho_air) * h.c_y * h.A_L,
                     -h.rho_air * h.c_n * h.A_L * h.L_oa])
    spectral = mode == 1
    omega = np.ascontiguousarray(w._omega, dtype=float) if spectral else _empty(1)
    return (mode, omega, np.ascontiguousarray(w.phase if spectral else _empty(1), dtype=float),
            np.ascontiguousarray(w.amplitude if spectral else _empty(1), dtype=float),
            np.array([0.0, 0.0, w.speed, math.cos(w.direction), math.sin(w.direction)]), coef, _empty(len(omega)))


def _waves(models):
    if not models:
        return (_empty(7, 1), _empty(3, 1), _empty(1), _empty(5), np.zeros(2, np.bool_), _empty(5, 1))
    sea = models[0]
    if type(sea) is not Waves or sea._hull_rows[0] is not None or not sea.hulls[0].planar_loads:
        return None
    h = sea.hulls[0]
    comp = np.array([sea.omega, sea.k, sea._cos, sea._sin, sea._kx, sea._ky, sea.phase])
    return (comp, np.ascontiguousarray(sea._fk[0]), np.ascontiguousarray(sea._drift[0]),
            np.array([h.L, h.B, h.L * h.B, 0.5 * h.B * h.L ** 2, 0.5 * h.L * h.B ** 2]),
            np.array([sea.first_order, sea.drift]), _empty(5, comp.shape[1]))


def held_fields(models, n: int):
    """The arguments of :func:`update` after ``current`` and ``external`` for ``models`` (the
    task's environment, every model on each of the ``n`` vessels) as they are now, or None."""
    if not BLAS_OK:
        return None
    currents = [m for m in models if m.effect == "current"]
    forces = [m for m in models if m.effect == "force"]
    winds, seas = [m for m in forces if isinstance(m, Wind)], [m for m in forces if isinstance(m, Waves)]
    if len(currents) > 1 or len(winds) > 1 or len(seas) > 1 or len(winds) + len(seas) != len(forces):
        return None
    if seas and n > 1:  # numpy's (n, K) @ (K,) products are not update's n dot products (fastloop_kernels.wave_forces)
        return None
    parts = (_current(currents), _wind(winds), _waves(seas))
    if any(p is None for p in parts):
        return None
    order = np.array([1 if isinstance(m, Wind) else 2 for m in forces] or [0], dtype=_I)
    cur, wnd, wav = parts
    return (_empty(n, 3), _empty(n, 3), *cur, order, *wnd, *wav, _empty(3))
