"""The FT-DO as printed (``ftdo_oracle``): eqs. 17-19 fed the TRUE Delta (reproduction only).

Phi_e_hat' = Phi_e' + iota(e), Delta_hat = lambda Phi_e_hat + Phi_e', using the true
Phi_e' = Delta - lambda Phi_e. Not buildable; the simulator must call ``set_truth(delta_true)``
(Delta at the time of the coming ``update``, shape (n, 3)) before every ``update``.
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.observers.common import PhiObserver, check_observer_shapes, injection, measure_row, pick, sig_terms
from usv_mj.observers.ftdo import FTDOPaperSpec, FTDOSpec
from usv_mj.registry import OBSERVERS
from usv_mj.specs import spec

__all__ = ["FTDOOracleSpec", "FTDOOracle", "ftdo_oracle_kernel"]


@OBSERVERS.register("ftdo_oracle",
                    build=lambda s, *, dt, params, n: FTDOOracle(s, dt=dt, params=params, n=n))
@spec
class FTDOOracleSpec(FTDOPaperSpec):
    """The printed FT-DO with Table 2's gains; it has no integral state, so ``gamma1..3`` are
    accepted (as every FT-DO spec's) and unused."""


class FTDOOracle(PhiObserver):
    """Eqs. 16-18 as printed, fed the TRUE Delta through :meth:`set_truth` (reproduction only).

    Error dynamics: Phi_e_tilde' = -iota(Phi_e_tilde) exactly (eq. 21), Delta_tilde =
    lambda Phi_e_tilde (eq. 25)."""

    name = "ftdo_oracle"

    def __init__(self, gains: FTDOSpec = FTDOOracleSpec(), *, dt, params, n):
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
    check_observer_shapes(eta, nu, tau_applied, delta_hat_out, delta_hat)
    lam = g[0]
    first = np.isnan(delta_prev[0, 0])  # first update: rectangle rule with the first truth
    for i in range(eta.shape[0]):
        x0, x1, x2, acc0, acc1, acc2 = measure_row(eta, nu, tau_applied, mass_inv, cs, cs_prev, i)
        for j in range(3):
            phi_e_prev = phi_e[i, j]
            e_prev = phi_e_prev - phi_e_hat[i, j]
            phi[i, j] += dt * (pick(j, acc0, acc1, acc2) + lam * phi_e_prev)
            phi_e[i, j] = pick(j, x0, x1, x2) - phi[i, j]
            d_prev = delta_true[i, j] if first else delta_prev[i, j]
            rate = 0.5 * (d_prev + delta_true[i, j]) - lam * phi_e_prev
            phi_e_hat[i, j] += dt * (rate + sig_terms(e_prev, g[1], g[2], g[3], g[4], g[5]))
            delta_prev[i, j] = delta_true[i, j]
            delta_hat[i, j] = lam * phi_e_hat[i, j] + (delta_true[i, j] - lam * phi_e[i, j])
            delta_hat_out[i, j] = delta_hat[i, j]
