"""Disturbance observers: estimates of the lumped disturbance Delta [units of eta''].

The paper's plant (Li et al. 2023, eq. 15): x1' = x2, x2' = R M^-1 tau + Delta with

    Delta = d(t) + R M^-1 (-C(nu) nu - D(nu) nu) + R S(r) nu           (:func:`lumped_disturbance`)

(d(t) the world-frame acceleration of the external disturbance delta = M R^T d, eq. 6; the last
term is R' nu, which eq. 14 folds into C~). All observers share the auxiliary variable of eq. 16

    Phi' = R M^-1 tau + lambda Phi_e,      Phi_e = x2 - Phi,   so   Phi_e' = Delta - lambda Phi_e.

Kinds (see docs/paper.md, "FT-DO"):

* ``ftdo`` -- buildable fixed-time observer (measured eta, nu and the applied tau only). The
  unknown Phi_e' in eqs. 17-18 is replaced by its estimate -lambda Phi_e + z_hat, and z_hat is
  driven by the same fixed-time injection one exponent step down (the uniform robust exact
  differentiator structure of Cruz-Zavala, Moreno & Fridman 2011, IEEE TAC 56(11)):

      e = Phi_e - Phi_e_hat
      Phi_e_hat' = -lambda Phi_e + z_hat + a1 sig^b1(e) + a2 sig^b2(e) + a3 e
      z_hat'     = g1 sig^(2 b1 - 1)(e) + g2 sig^(2 b2 - 1)(e) + g3 e
      Delta_hat  = lambda Phi_e + Phi_e_hat' = z_hat + a1 sig^b1(e) + a2 sig^b2(e) + a3 e

  so e' = Delta - Delta_hat: the estimation error is the derivative of the observer error.
  With g = 0 (``ftdo_paper``, the paper's gains only) it is a first-order output-injection
  observer, e' = Delta - iota(e), which lags (numbers in docs/paper.md).
* ``ftdo_oracle`` -- eqs. 16-18 as printed: Phi_e_hat' = Phi_e' + iota(e), Delta_hat =
  lambda Phi_e_hat + Phi_e', using the TRUE Phi_e' = Delta - lambda Phi_e. Not buildable; for
  reproduction only. The simulator must call ``set_truth(delta_true)`` (Delta at the time of
  the coming ``update``, shape (n, 3)) before every ``update``.
* ``eso`` -- linear extended state observer on the measured velocity x2 (Gao 2003, "Scaling and
  bandwidth-parameterization based controller tuning", ACC; Han 2009, IEEE TIE 56(3)):
  x2_hat' = R M^-1 tau + z_hat + 2 w0 (x2 - x2_hat), z_hat' = w0^2 (x2 - x2_hat).
* ``none`` -- Delta_hat = 0.

Discretisation: ``update`` is called every ``dt`` after the state is measured, with the tau held
over the last period; Phi is advanced with the trapezoidal mean of R, the observer by forward
Euler on the innovation computed against the model prediction.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numba
import numpy as np
from numba.core.errors import NumbaError

from usv_mj.controllers.common import as_fleet_arrays, check_positive, check_range, gains_from_spec, rotate
from usv_mj.hydrodynamics import coriolis, damping, mass_matrix, rotation

__all__ = ["FTDOGains", "ESOGains", "Observer", "FTDO", "FTDOOracle", "ESO", "NoObserver",
           "make_observer", "OBSERVER_KINDS", "lumped_disturbance", "injection"]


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


@dataclass(frozen=True, kw_only=True)
class FTDOGains:
    """Gains of the FT-DO (eqs. 16-18). ``lam`` [1/s] (lambda); injection ``alpha1..3``
    [1/s on (m/s)^(1-beta)], exponents ``0 < beta1 < 1 < beta2``; the buildable observer's
    integral gains ``gamma1..3`` [1/s^2 ...] (exponents 2 beta1 - 1 and 2 beta2 - 1). The paper
    has no gamma (its observer is not buildable); ``gamma = 0`` is the first-order form.
    ``phi_tilde0`` [m/s]: initial observer error Phi_e(0) - Phi_e_hat(0) (Phi_e(0) = 0): a
    number, a tuple of n (one per vessel, all axes) or an (n, 3) nested tuple."""

    lam: float = 1.0
    alpha1: float = 10.0
    alpha2: float = 10.0
    alpha3: float = 40.0
    beta1: float = 0.85
    beta2: float = 1.15
    gamma1: float = 50.0
    gamma2: float = 50.0
    gamma3: float = 400.0
    phi_tilde0: float | tuple = 0.0

    def __post_init__(self):
        check_positive(self, "lam", "alpha1", "alpha2", "alpha3")
        check_positive(self, "gamma1", "gamma2", "gamma3", allow_zero=True)
        check_range(self, "beta1", 0.5, 1.0)
        check_range(self, "beta2", 1.0, np.inf)
        if not np.all(np.isfinite(np.asarray(self.phi_tilde0, dtype=float))):
            raise ValueError(f"FTDOGains.phi_tilde0 = {self.phi_tilde0!r}: expected a finite number [m/s]")

    @classmethod
    def paper(cls) -> "FTDOGains":
        """Table 2: lambda = 1, alpha_i = 0.15, beta1 = 0.85, beta2 = 1.15; gamma = 0."""
        return cls(lam=1.0, alpha1=0.15, alpha2=0.15, alpha3=0.15, beta1=0.85, beta2=1.15,
                   gamma1=0.0, gamma2=0.0, gamma3=0.0)

    @classmethod
    def default(cls) -> "FTDOGains":
        """The buildable default (same exponents as Table 2): the linear part has the error
        polynomial s^2 + alpha3 s + gamma3 = (s + 20)^2 (bandwidth 20 rad/s, 30x the fastest
        d_leader harmonic pi/5 rad/s); the fractional terms add the fixed-time behaviour at
        large errors (beta2 terms) and near zero (beta1 terms)."""
        return cls()


@dataclass(frozen=True, kw_only=True)
class ESOGains:
    """Linear ESO bandwidth ``omega0`` [rad/s] (Gao 2003): gains 2 omega0 and omega0^2."""

    omega0: float = 20.0

    def __post_init__(self):
        check_positive(self, "omega0")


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


@numba.njit(cache=True)
def _check_observer_shapes(eta, nu, tau, delta_hat_out, delta_hat):
    n = delta_hat.shape[0]
    if (eta.shape[0] != n or nu.shape[0] != n or tau.shape[0] != n or delta_hat_out.shape[0] != n
            or eta.shape[1] != 3 or nu.shape[1] != 3 or tau.shape[1] != 3 or delta_hat_out.shape[1] != 3):
        raise ValueError("observer kernel: expected eta, nu, tau_applied, delta_hat_out (n, 3)")


@numba.njit(cache=True)
def _measure_row(eta, nu, tau, mass_inv, cs, cs_prev, i):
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
def _pick(j, v0, v1, v2):
    return v0 if j == 0 else (v1 if j == 1 else v2)


class NoObserver(Observer):
    """Delta_hat = 0 (whatever ``delta_hat`` holds: zero after ``reset``)."""

    name = "none"

    def kernel_spec(self):
        """``(no_observer_kernel, (delta_hat (n, 3),))``; see :class:`Observer`."""
        return no_observer_kernel, self._state


@numba.njit(cache=True)
def no_observer_kernel(eta, nu, tau_applied, dt, delta_hat_out, delta_hat):
    """delta_hat_out = delta_hat (the inputs are ignored)."""
    if delta_hat_out.shape[0] != delta_hat.shape[0] or delta_hat_out.shape[1] != 3:
        raise ValueError("observer kernel: expected delta_hat_out (n, 3)")
    for i in range(delta_hat.shape[0]):
        for j in range(3):
            delta_hat_out[i, j] = delta_hat[i, j]


class _PhiObserver(Observer):
    """Shared auxiliary variable Phi (eq. 16) and the measured Phi_e = x2 - Phi."""

    def __init__(self, gains: FTDOGains, *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n)
        self.gains = gains
        self.phi = np.zeros((n, 3))
        self.phi_e = np.zeros((n, 3))
        self.phi_e_hat = np.zeros((n, 3))
        self.internals = {"phi_e": self.phi_e, "phi_e_hat": self.phi_e_hat}

    def reset(self, t, eta, nu):
        self.phi[:] = self._x2(eta, nu)
        self.phi_e[:] = 0.0
        e0 = np.asarray(self.gains.phi_tilde0, dtype=float)
        self.phi_e_hat[:] = -(e0[:, None] if e0.ndim == 1 else e0)
        self.delta_hat[:] = 0.0

    def _advance_phi(self, eta, nu, tau):
        """Phi(t) from Phi(t - dt) (eq. 16, trapezoidal R); returns Phi_e(t - dt)."""
        x2 = self._x2(eta, nu)
        accel = self._input_acceleration(tau)
        phi_e_prev = self.phi_e.copy()
        self.phi += self.dt * (accel + self.gains.lam * phi_e_prev)
        self.phi_e[:] = x2 - self.phi
        return phi_e_prev


class FTDO(_PhiObserver):
    """Buildable FT-DO (module docstring); state Phi, Phi_e_hat, z_hat ``(n, 3)``."""

    name = "ftdo"

    def __init__(self, gains: FTDOGains = FTDOGains.default(), *, dt, params, n):
        super().__init__(gains, dt=dt, params=params, n=n)
        self.z_hat = np.zeros((n, 3))
        self.internals["z_hat"] = self.z_hat
        g = gains
        self._gain_vector = np.array([g.lam, g.alpha1, g.alpha2, g.alpha3, g.beta1, g.beta2,
                                      g.gamma1, g.gamma2, g.gamma3], dtype=float)
        self._state = (self._gain_vector, self.mass_inv, self._cs, self._cs_prev, self.phi, self.phi_e,
                       self.phi_e_hat, self.z_hat, self.delta_hat)

    def reset(self, t, eta, nu):
        super().reset(t, eta, nu)
        self.z_hat[:] = 0.0

    def update(self, t, eta, nu, tau):
        return self._run(ftdo_kernel, eta, nu, tau)

    def kernel_spec(self):
        """``(ftdo_kernel, (gains, M^-1, cos/sin psi, previous cos/sin psi, Phi, Phi_e,
        Phi_e_hat, z_hat, delta_hat))``; see :class:`Observer`."""
        return ftdo_kernel, self._state

    def update_numpy(self, t, eta, nu, tau):
        """The same update in plain numpy (the readable reference the compiled kernel must match)."""
        g = self.gains
        phi_e_prev = self._advance_phi(eta, nu, tau)
        self.phi_e_hat += self.dt * (self.z_hat - g.lam * phi_e_prev)   # model prediction
        e = self.phi_e - self.phi_e_hat                                   # innovation
        iota = injection(e, g.alpha1, g.alpha2, g.alpha3, g.beta1, g.beta2)
        self.phi_e_hat += self.dt * iota
        self.delta_hat[:] = self.z_hat + iota
        if g.gamma1 or g.gamma2 or g.gamma3:
            self.z_hat += self.dt * injection(e, g.gamma1, g.gamma2, g.gamma3, 2 * g.beta1 - 1, 2 * g.beta2 - 1)
        return self.delta_hat


@numba.njit(cache=True)
def _sig_terms(e, c1, c2, c3, p1, p2):
    """c1 sig^p1(e) + c2 sig^p2(e) + c3 e for a scalar (as :func:`injection`)."""
    a = abs(e)
    if a == 0.0:
        return 0.0
    v = c1 * a ** p1 + c2 * a ** p2 + c3 * a
    return v if e > 0 else -v


@numba.njit(cache=True)
def ftdo_kernel(eta, nu, tau_applied, dt, delta_hat_out, g, mass_inv, cs, cs_prev, phi, phi_e, phi_e_hat,
                z_hat, delta_hat):
    """Compiled :meth:`FTDO.update_numpy`: per vessel and axis, no allocation; ``g`` = [lam,
    alpha1..3, beta1, beta2, gamma1..3]."""
    _check_observer_shapes(eta, nu, tau_applied, delta_hat_out, delta_hat)
    lam = g[0]
    integral = g[6] != 0.0 or g[7] != 0.0 or g[8] != 0.0
    for i in range(eta.shape[0]):
        x0, x1, x2, acc0, acc1, acc2 = _measure_row(eta, nu, tau_applied, mass_inv, cs, cs_prev, i)
        for j in range(3):
            phi_e_prev = phi_e[i, j]
            phi[i, j] += dt * (_pick(j, acc0, acc1, acc2) + lam * phi_e_prev)
            phi_e[i, j] = _pick(j, x0, x1, x2) - phi[i, j]
            phi_e_hat[i, j] += dt * (z_hat[i, j] - lam * phi_e_prev)
            e = phi_e[i, j] - phi_e_hat[i, j]
            iota = _sig_terms(e, g[1], g[2], g[3], g[4], g[5])
            phi_e_hat[i, j] += dt * iota
            delta_hat[i, j] = z_hat[i, j] + iota
            delta_hat_out[i, j] = delta_hat[i, j]
            if integral:
                z_hat[i, j] += dt * _sig_terms(e, g[6], g[7], g[8], 2.0 * g[4] - 1.0, 2.0 * g[5] - 1.0)


class FTDOOracle(_PhiObserver):
    """Eqs. 16-18 as printed, fed the TRUE Delta through :meth:`set_truth` (reproduction only).

    Error dynamics: Phi_e_tilde' = -iota(Phi_e_tilde) exactly (eq. 21), Delta_tilde =
    lambda Phi_e_tilde (eq. 25)."""

    name = "ftdo_oracle"

    def __init__(self, gains: FTDOGains = FTDOGains.paper(), *, dt, params, n):
        super().__init__(gains, dt=dt, params=params, n=n)
        self.delta_true = np.zeros((n, 3))
        self._delta_prev = np.zeros((n, 3))
        self._have_truth = False
        g = gains
        self._state = (np.array([g.lam, g.alpha1, g.alpha2, g.alpha3, g.beta1, g.beta2], dtype=float),
                       self.mass_inv, self._cs, self._cs_prev, self.phi, self.phi_e, self.phi_e_hat,
                       self.delta_true, self._delta_prev, self.delta_hat)

    def set_truth(self, delta_true) -> None:
        """Delta (n, 3) [eta'' units] at the time of the next ``update`` (the oracle's input)."""
        self.delta_true[:] = delta_true
        self._have_truth = True

    def reset(self, t, eta, nu):
        super().reset(t, eta, nu)
        self._delta_prev[:] = np.nan  # first update: rectangle rule with the first truth
        self._have_truth = False

    def update(self, t, eta, nu, tau):
        if not self._have_truth:
            raise RuntimeError("ftdo_oracle.update: set_truth(delta_true) must be called before every update")
        self._have_truth = False
        return self._run(ftdo_oracle_kernel, eta, nu, tau)

    def kernel_spec(self):
        """``(ftdo_oracle_kernel, (gains, M^-1, cos/sin psi, previous cos/sin psi, Phi, Phi_e,
        Phi_e_hat, delta_true, previous delta_true, delta_hat))``: write the true Delta into
        ``state[7]`` (``delta_true``) before every call; see :class:`Observer`."""
        return ftdo_oracle_kernel, self._state

    def update_numpy(self, t, eta, nu, tau):
        """The same update in plain numpy (the readable reference the compiled kernel must match)."""
        if not self._have_truth:
            raise RuntimeError("ftdo_oracle.update: set_truth(delta_true) must be called before every update")
        g = self.gains
        e_prev = self.phi_e - self.phi_e_hat
        phi_e_prev = self._advance_phi(eta, nu, tau)
        # eq. 18 over the last period: the increment of Phi_e is int Delta dt minus the
        # lambda Phi_e(t - dt) dt that _advance_phi used; int Delta dt by the trapezoidal rule
        if np.isnan(self._delta_prev[0, 0]):
            self._delta_prev[:] = self.delta_true
        rate = 0.5 * (self._delta_prev + self.delta_true) - g.lam * phi_e_prev
        self.phi_e_hat += self.dt * (rate + injection(e_prev, g.alpha1, g.alpha2, g.alpha3, g.beta1, g.beta2))
        self._delta_prev[:] = self.delta_true
        phi_e_dot = self.delta_true - g.lam * self.phi_e                  # true Phi_e'(t)
        self.delta_hat[:] = g.lam * self.phi_e_hat + phi_e_dot             # eq. 17
        self._have_truth = False
        return self.delta_hat


@numba.njit(cache=True)
def ftdo_oracle_kernel(eta, nu, tau_applied, dt, delta_hat_out, g, mass_inv, cs, cs_prev, phi, phi_e,
                       phi_e_hat, delta_true, delta_prev, delta_hat):
    """Compiled :meth:`FTDOOracle.update_numpy`; ``g`` as :func:`ftdo_kernel`'s."""
    _check_observer_shapes(eta, nu, tau_applied, delta_hat_out, delta_hat)
    lam = g[0]
    first = np.isnan(delta_prev[0, 0])  # first update: rectangle rule with the first truth
    for i in range(eta.shape[0]):
        x0, x1, x2, acc0, acc1, acc2 = _measure_row(eta, nu, tau_applied, mass_inv, cs, cs_prev, i)
        for j in range(3):
            phi_e_prev = phi_e[i, j]
            e_prev = phi_e_prev - phi_e_hat[i, j]
            phi[i, j] += dt * (_pick(j, acc0, acc1, acc2) + lam * phi_e_prev)
            phi_e[i, j] = _pick(j, x0, x1, x2) - phi[i, j]
            d_prev = delta_true[i, j] if first else delta_prev[i, j]
            rate = 0.5 * (d_prev + delta_true[i, j]) - lam * phi_e_prev
            phi_e_hat[i, j] += dt * (rate + _sig_terms(e_prev, g[1], g[2], g[3], g[4], g[5]))
            delta_prev[i, j] = delta_true[i, j]
            delta_hat[i, j] = lam * phi_e_hat[i, j] + (delta_true[i, j] - lam * phi_e[i, j])
            delta_hat_out[i, j] = delta_hat[i, j]


class ESO(Observer):
    """Linear ESO on x2 = eta'; state x2_hat, z_hat ``(n, 3)``."""

    name = "eso"

    def __init__(self, gains: ESOGains = ESOGains(), *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n)
        self.gains = gains
        self.x2_hat = np.zeros((n, 3))
        self.internals = {"x2_hat": self.x2_hat}
        self._state = (np.array([gains.omega0], dtype=float), self.mass_inv, self._cs, self._cs_prev,
                       self.x2_hat, self.delta_hat)

    def reset(self, t, eta, nu):
        self.x2_hat[:] = self._x2(eta, nu)
        self.delta_hat[:] = 0.0

    def update(self, t, eta, nu, tau):
        return self._run(eso_kernel, eta, nu, tau)

    def kernel_spec(self):
        """``(eso_kernel, (omega0 (1,), M^-1, cos/sin psi, previous cos/sin psi, x2_hat,
        delta_hat))``; see :class:`Observer`."""
        return eso_kernel, self._state

    def update_numpy(self, t, eta, nu, tau):
        """The same update in plain numpy (the readable reference the compiled kernel must match)."""
        w = self.gains.omega0
        x2 = self._x2(eta, nu)
        self.x2_hat += self.dt * (self._input_acceleration(tau) + self.delta_hat)   # prediction
        e = x2 - self.x2_hat
        self.x2_hat += self.dt * 2 * w * e
        self.delta_hat += self.dt * w * w * e
        return self.delta_hat


@numba.njit(cache=True)
def eso_kernel(eta, nu, tau_applied, dt, delta_hat_out, g, mass_inv, cs, cs_prev, x2_hat, delta_hat):
    """Compiled :meth:`ESO.update_numpy`; ``g`` = [omega0]."""
    _check_observer_shapes(eta, nu, tau_applied, delta_hat_out, delta_hat)
    w = g[0]
    for i in range(eta.shape[0]):
        x0, x1, x2, acc0, acc1, acc2 = _measure_row(eta, nu, tau_applied, mass_inv, cs, cs_prev, i)
        for j in range(3):
            x2_hat[i, j] += dt * (_pick(j, acc0, acc1, acc2) + delta_hat[i, j])
            e = _pick(j, x0, x1, x2) - x2_hat[i, j]
            x2_hat[i, j] += dt * 2 * w * e
            delta_hat[i, j] += dt * w * w * e
            delta_hat_out[i, j] = delta_hat[i, j]


OBSERVER_KINDS = ("ftdo", "ftdo_paper", "ftdo_oracle", "eso", "none")


def make_observer(spec: dict, *, dt: float, params, n: int) -> Observer:
    """An observer from ``{"kind": ..., <gain>: value}``: ``ftdo`` (default gains),
    ``ftdo_paper`` (Table 2 gains, gamma = 0), ``ftdo_oracle`` (Table 2 gains, true Delta),
    ``eso`` (``omega0``), ``none``. Gain keys override the preset."""
    kind = spec.get("kind")
    if kind not in OBSERVER_KINDS:
        raise ValueError(f"observer.kind: {kind!r}, expected one of {', '.join(OBSERVER_KINDS)}")
    if kind == "none":
        unknown = sorted(set(spec) - {"kind"})
        if unknown:
            raise ValueError(f"observer.{unknown[0]}: unknown key; kind 'none' takes no gains")
        return NoObserver(dt=dt, params=params, n=n)
    if kind == "eso":
        return ESO(gains_from_spec(ESOGains(), spec, where="observer"), dt=dt, params=params, n=n)
    base = FTDOGains.default() if kind == "ftdo" else FTDOGains.paper()
    gains = gains_from_spec(base, spec, where="observer")
    cls = FTDOOracle if kind == "ftdo_oracle" else FTDO
    obs = cls(gains, dt=dt, params=params, n=n)
    obs.name = kind
    return obs
