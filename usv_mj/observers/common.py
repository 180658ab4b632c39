"""Shared pieces of the disturbance observers: the lumped disturbance, the injection term, the
:class:`Observer` base, the auxiliary variable Phi of eq. 16 and the compiled row helpers.

The paper's plant (Li et al. 2023, eq. 15): x1' = x2, x2' = R M^-1 tau + Delta with

    Delta = d(t) + R M^-1 (-C(nu) nu - D(nu) nu) + R S(r) nu           (:func:`lumped_disturbance`)

(d(t) the world-frame acceleration of the external disturbance delta = M R^T d, eq. 6; the last
term is R' nu, which eq. 14 folds into C~). The FT-DO kinds share the auxiliary variable of eq. 16

    Phi' = R M^-1 tau + lambda Phi_e,      Phi_e = x2 - Phi,   so   Phi_e' = Delta - lambda Phi_e.

Discretisation: ``update`` is called every ``dt`` after the state is measured, with the tau held
over the last period; Phi is advanced with the trapezoidal mean of R, the observer by forward
Euler on the innovation computed against the model prediction.
"""
from __future__ import annotations

import numba
import numpy as np
from numba.core.errors import NumbaError

from usv_mj.controllers.common import as_fleet_arrays, rotate
from usv_mj.hydrodynamics import coriolis, damping, mass_matrix, rotation
from usv_mj.specs import SpecError

__all__ = ["lumped_disturbance", "injection", "Observer", "PhiObserver", "check_observer_shapes", "measure_row",
           "pick", "sig_terms"]


def lumped_disturbance(params, eta, nu, d) -> np.ndarray:
    """Delta = eta'' - R M^-1 tau = d + R M^-1 (-C nu - D nu) + R S(r) nu, shape (n, 3).

    ``d`` is the world-frame disturbance acceleration (n, 3) or (3,) [m/s^2, m/s^2, rad/s^2].
    """
    eta, nu = np.asarray(eta, float), np.asarray(nu, float)
    rot = rotation(eta[..., 2])
    cd = coriolis(params, nu) + damping(params, nu)
    body = -np.linalg.solve(mass_matrix(params), np.einsum("...ij,...j->...i", cd, nu)[..., None])[..., 0]
    r = nu[..., 2]
    s_nu = np.stack([-r * nu[..., 1], r * nu[..., 0], np.zeros_like(r)], -1)  # S(r) nu
    return np.asarray(d, float) + np.einsum("...ij,...j->...i", rot, body + s_nu)


def injection(e, c1, c2, c3, p1, p2):
    """c1 sig^p1(e) + c2 sig^p2(e) + c3 e (eq. 18's correction term)."""
    a = np.abs(e)
    return np.sign(e) * (c1 * a ** p1 + c2 * a ** p2 + c3 * a)


class Observer:
    """Base: ``reset(t, eta, nu)``, then ``update(t, eta, nu, tau) -> Delta_hat (n, 3)`` once per
    period ``dt``; ``internals`` holds (n, k) arrays to log. The returned array is the
    observer's own ``delta_hat``, overwritten by the next ``update``: copy it to keep it.

    Compiled-loop protocol (observers that have one define ``kernel_spec``; the base class
    does not, so ``hasattr(obs, "kernel_spec")`` tells): ``kernel, state = obs.kernel_spec()``
    gives a ``numba.njit`` function and a tuple of the observer's arrays such that, inside
    or outside compiled code,

        kernel(eta, nu, tau_applied, dt, delta_hat_out, *state)

    is one ``update``: it reads ``eta, nu, tau_applied (n, 3)`` (C-contiguous float64, tau the
    force held over the last period), advances the observer by ``dt`` in the ``state`` arrays
    in place and writes Delta_hat into ``delta_hat_out (n, 3)`` (and into ``obs.delta_hat``,
    which is part of ``state``; passing ``obs.delta_hat`` itself as the output is fine). Pass
    ``dt = obs.dt`` for the same numbers as ``update`` (bit for bit). ``state`` aliases the
    observer's attributes and ``reset`` writes into the same arrays, so a spec taken once
    stays valid and compiled and Python calls may be interleaved. ``FTDOOracle``: its state
    holds ``delta_true``; the caller writes the true Delta there before every call (what
    ``set_truth`` does; the compiled path cannot check that it was done). The state tuple holds
    arrays only (gains packed in a float64 vector). Shapes are checked (``ValueError``).
    """

    name = "observer"

    def __init__(self, *, dt, params, n):
        if not dt > 0:
            raise ValueError(f"observer dt = {dt!r}: expected a positive period [s]")
        if len(params) != n:
            raise ValueError(f"observer: params describe {len(params)} vessels, n = {n}")
        self.dt, self.n = float(dt), int(n)
        self.mass_inv = np.linalg.inv(np.broadcast_to(mass_matrix(params), (n, 3, 3)))
        self.delta_hat = np.zeros((n, 3))
        self._cs = np.zeros((2, n))
        self._cs_prev = np.zeros((2, n))
        self.internals: dict[str, np.ndarray] = {}
        self._state = (self.delta_hat,)

    def reset(self, t, eta, nu) -> None:
        self.delta_hat[:] = 0.0

    def update(self, t, eta, nu, tau) -> np.ndarray:
        return self.delta_hat

    _convert = False  # set once a call needed converted inputs (numba retries failed typing per call)

    def _run(self, kernel, eta, nu, tau):
        """``kernel`` into ``delta_hat``. Inputs that are not (n, 3) arrays (lists, (3,) rows to
        broadcast) are converted and the call retried; from then on this observer converts
        first (a failed numba typing costs ~2 ms, the conversion a few us)."""
        if not self._convert:
            try:
                kernel(eta, nu, tau, self.dt, self.delta_hat, *self._state)
                return self.delta_hat
            except (NumbaError, ValueError):
                self._convert = True
        eta, nu, tau = as_fleet_arrays((self.n, 3), eta, nu, tau)
        kernel(eta, nu, tau, self.dt, self.delta_hat, *self._state)
        return self.delta_hat

    def _x2(self, eta, nu):
        """Store cos/sin psi of this sample and return x2 = R(psi) nu."""
        psi = np.asarray(eta, float)[:, 2]
        self._cs_prev[:] = self._cs
        self._cs[0], self._cs[1] = np.cos(psi), np.sin(psi)
        return rotate(self._cs[0], self._cs[1], np.asarray(nu, float))

    def _input_acceleration(self, tau):
        """R M^-1 tau over the last period, R the trapezoidal mean of both ends (linear in cos, sin)."""
        body = np.matmul(self.mass_inv, np.asarray(tau, float)[:, :, None])[:, :, 0]
        mean = 0.5 * (self._cs + self._cs_prev)
        return rotate(mean[0], mean[1], body)


@numba.njit(cache=True, inline="always")
def check_observer_shapes(eta, nu, tau, delta_hat_out, delta_hat):
    n = delta_hat.shape[0]
    if (eta.shape[0] != n or nu.shape[0] != n or tau.shape[0] != n or delta_hat_out.shape[0] != n
            or eta.shape[1] != 3 or nu.shape[1] != 3 or tau.shape[1] != 3 or delta_hat_out.shape[1] != 3):
        raise ValueError("observer kernel: expected eta, nu, tau_applied, delta_hat_out (n, 3)")


@numba.njit(cache=True, inline="always")
def measure_row(eta, nu, tau, mass_inv, cs, cs_prev, i):
    """Vessel i of :meth:`Observer._x2` and :meth:`Observer._input_acceleration`: stores
    cos/sin psi, returns x2 = R nu (3 floats) and R_mean M^-1 tau (3 floats)."""
    c, s = np.cos(eta[i, 2]), np.sin(eta[i, 2])
    cs_prev[0, i], cs_prev[1, i] = cs[0, i], cs[1, i]
    cs[0, i], cs[1, i] = c, s
    cm, sm = 0.5 * (c + cs_prev[0, i]), 0.5 * (s + cs_prev[1, i])
    b0 = mass_inv[i, 0, 0] * tau[i, 0] + mass_inv[i, 0, 1] * tau[i, 1] + mass_inv[i, 0, 2] * tau[i, 2]
    b1 = mass_inv[i, 1, 0] * tau[i, 0] + mass_inv[i, 1, 1] * tau[i, 1] + mass_inv[i, 1, 2] * tau[i, 2]
    b2 = mass_inv[i, 2, 0] * tau[i, 0] + mass_inv[i, 2, 1] * tau[i, 1] + mass_inv[i, 2, 2] * tau[i, 2]
    return (c * nu[i, 0] - s * nu[i, 1], s * nu[i, 0] + c * nu[i, 1], nu[i, 2],
            cm * b0 - sm * b1, sm * b0 + cm * b1, b2)


@numba.njit(cache=True)
def pick(j, v0, v1, v2):
    return v0 if j == 0 else (v1 if j == 1 else v2)


class PhiObserver(Observer):
    """Shared auxiliary variable Phi (eq. 16) and the measured Phi_e = x2 - Phi; ``gains``: an
    :class:`~usv_mj.observers.ftdo.FTDOSpec` (``lam``, ``phi_tilde0`` are read here)."""

    def __init__(self, gains, *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n)
        self.gains = gains
        self.phi = np.zeros((n, 3))
        self.phi_e = np.zeros((n, 3))
        self.phi_e_hat = np.zeros((n, 3))
        self.internals = {"phi_e": self.phi_e, "phi_e_hat": self.phi_e_hat}
        e0 = np.asarray(gains.phi_tilde0, dtype=float)
        try:
            self._phi_e_hat0 = np.broadcast_to(-(e0[:, None] if e0.ndim == 1 else e0), (n, 3))
        except ValueError:
            raise SpecError("phi_tilde0", gains.phi_tilde0, f"expected one number, {n} numbers (one per vessel) "
                                                            f"or {n} lists of 3 numbers") from None

    def reset(self, t, eta, nu):
        self.phi[:] = self._x2(eta, nu)
        self.phi_e[:] = 0.0
        self.phi_e_hat[:] = self._phi_e_hat0
        self.delta_hat[:] = 0.0

    def _advance_phi(self, eta, nu, tau):
        """Phi(t) from Phi(t - dt) (eq. 16, trapezoidal R); returns Phi_e(t - dt)."""
        x2 = self._x2(eta, nu)
        accel = self._input_acceleration(tau)
        phi_e_prev = self.phi_e.copy()
        self.phi += self.dt * (accel + self.gains.lam * phi_e_prev)
        self.phi_e[:] = x2 - self.phi
        return phi_e_prev


@numba.njit(cache=True)
def sig_terms(e, c1, c2, c3, p1, p2):
    """c1 sig^p1(e) + c2 sig^p2(e) + c3 e for a scalar (as :func:`injection`)."""
    a = abs(e)
    if a == 0.0:
        return 0.0
    v = c1 * a ** p1 + c2 * a ** p2 + c3 * a
    return v if e > 0 else -v


