"""The buildable fixed-time disturbance observer (``ftdo``) and the paper's gains (``ftdo_paper``).

Measured eta, nu and the applied tau only. The unknown Phi_e' in eqs. 17-18 is replaced by its
estimate -lambda Phi_e + z_hat, and z_hat is driven by the same fixed-time injection one
exponent step down (the uniform robust exact differentiator structure of Cruz-Zavala, Moreno &
Fridman 2011, IEEE TAC 56(11)):

    e = Phi_e - Phi_e_hat
    Phi_e_hat' = -lambda Phi_e + z_hat + a1 sig^b1(e) + a2 sig^b2(e) + a3 e
    z_hat'     = g1 sig^(2 b1 - 1)(e) + g2 sig^(2 b2 - 1)(e) + g3 e
    Delta_hat  = lambda Phi_e + Phi_e_hat' = z_hat + a1 sig^b1(e) + a2 sig^b2(e) + a3 e

so e' = Delta - Delta_hat: the estimation error is the derivative of the observer error.
With g = 0 (``ftdo_paper``, the paper's gains only) it is a first-order output-injection
observer, e' = Delta - iota(e), which lags (numbers in docs/paper.md).
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.observers.common import PhiObserver, check_observer_shapes, injection, measure_row, pick, sig_terms
from usv_mj.registry import OBSERVERS
from usv_mj.specs import field, spec

__all__ = ["FTDOSpec", "FTDOPaperSpec", "FTDOGains", "FTDO", "ftdo_kernel", "TABLE2"]

TABLE2 = dict(lam=1.0, alpha1=0.15, alpha2=0.15, alpha3=0.15, beta1=0.85, beta2=1.15,
              gamma1=0.0, gamma2=0.0, gamma3=0.0)  # Li et al. (2023), Table 2; the paper has no gamma


def _build(s, *, dt, params, n) -> "FTDO":
    """The FT-DO of ``s``, named after its kind (``ftdo`` or ``ftdo_paper``)."""
    return FTDO(s, dt=dt, params=params, n=n, name=s.kind)


@OBSERVERS.register("ftdo", build=_build)
@spec
class FTDOSpec:
    """Gains of the FT-DO (eqs. 17-19) with the buildable observer's integral gains ``gamma``
    (exponents 2 beta1 - 1 and 2 beta2 - 1; ``gamma = 0`` is the first-order form).

    Defaults: the buildable default (same exponents as Table 2): the linear part has the error
    polynomial s^2 + alpha3 s + gamma3 = (s + 20)^2 (bandwidth 20 rad/s, 30x the fastest
    d_leader harmonic pi/5 rad/s); the fractional terms add the fixed-time behaviour at large
    errors (beta2 terms) and near zero (beta1 terms).
    """

    lam: float = field(1.0, unit="1/s", gt=0, doc="lambda, the rate of Phi_e in Phi' (eq. 16)")
    alpha1: float = field(10.0, unit="(m/s)^(1-beta1)/s", gt=0, doc="gain of sig^beta1(e) in the injection")
    alpha2: float = field(10.0, unit="(m/s)^(1-beta2)/s", gt=0, doc="gain of sig^beta2(e) in the injection")
    alpha3: float = field(40.0, unit="1/s", gt=0, doc="gain of e in the injection")
    beta1: float = field(0.85, unit="-", gt=0.5, lt=1, doc="low injection exponent (2 beta1 - 1 > 0)")
    beta2: float = field(1.15, unit="-", gt=1, doc="high injection exponent")
    gamma1: float = field(50.0, unit="(m/s)^(2-2beta1)/s^2", ge=0, doc="gain of sig^(2 beta1 - 1)(e) in z_hat'")
    gamma2: float = field(50.0, unit="(m/s)^(2-2beta2)/s^2", ge=0, doc="gain of sig^(2 beta2 - 1)(e) in z_hat'")
    gamma3: float = field(400.0, unit="1/s^2", ge=0, doc="gain of e in z_hat'")
    phi_tilde0: float | tuple[float, ...] | tuple[tuple[float, float, float], ...] = field(
        0.0, unit="m/s", min_len=1, doc="Phi_e(0) - Phi_e_hat(0): one number, one per vessel or one (n, 3) table")

    @classmethod
    def paper(cls) -> "FTDOPaperSpec":
        """Table 2: lambda = 1, alpha_i = 0.15, beta1 = 0.85, beta2 = 1.15; gamma = 0 (the
        ``ftdo_paper`` kind's defaults)."""
        return FTDOPaperSpec()

    @classmethod
    def default(cls) -> "FTDOSpec":
        """The buildable default (the ``ftdo`` kind's defaults)."""
        return FTDOSpec()


FTDOGains = FTDOSpec  # the former name (compare.py, analysis.py and tests import it)


def _table2(name: str):
    """:class:`FTDOSpec`'s field ``name`` (unit, bounds, doc) with Table 2's value as its default."""
    return field(TABLE2[name], **FTDOSpec.__dataclass_fields__[name].metadata["spec"])


@OBSERVERS.register("ftdo_paper", build=_build)
@spec
class FTDOPaperSpec(FTDOSpec):
    """The FT-DO with the paper's gains (Table 2) and gamma = 0: the buildable observer reduced
    to first-order output injection, which lags (docs/paper.md)."""

    lam: float = _table2("lam")
    alpha1: float = _table2("alpha1")
    alpha2: float = _table2("alpha2")
    alpha3: float = _table2("alpha3")
    beta1: float = _table2("beta1")
    beta2: float = _table2("beta2")
    gamma1: float = _table2("gamma1")
    gamma2: float = _table2("gamma2")
    gamma3: float = _table2("gamma3")


class FTDO(PhiObserver):
    """Buildable FT-DO (module docstring); state Phi, Phi_e_hat, z_hat ``(n, 3)``."""

    name = "ftdo"

    def __init__(self, gains: FTDOSpec = FTDOSpec(), *, dt, params, n, name: str = "ftdo"):
        super().__init__(gains, dt=dt, params=params, n=n)
        self.name = name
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
def ftdo_kernel(eta, nu, tau_applied, dt, delta_hat_out, g, mass_inv, cs, cs_prev, phi, phi_e, phi_e_hat,
                z_hat, delta_hat):
    """Compiled :meth:`FTDO.update_numpy`: per vessel and axis, no allocation; ``g`` = [lam,
    alpha1..3, beta1, beta2, gamma1..3]."""
    check_observer_shapes(eta, nu, tau_applied, delta_hat_out, delta_hat)
    lam = g[0]
    integral = g[6] != 0.0 or g[7] != 0.0 or g[8] != 0.0
    for i in range(eta.shape[0]):
        x0, x1, x2, acc0, acc1, acc2 = measure_row(eta, nu, tau_applied, mass_inv, cs, cs_prev, i)
        for j in range(3):
            phi_e_prev = phi_e[i, j]
            phi[i, j] += dt * (pick(j, acc0, acc1, acc2) + lam * phi_e_prev)
            phi_e[i, j] = pick(j, x0, x1, x2) - phi[i, j]
            phi_e_hat[i, j] += dt * (z_hat[i, j] - lam * phi_e_prev)
            e = phi_e[i, j] - phi_e_hat[i, j]
            iota = sig_terms(e, g[1], g[2], g[3], g[4], g[5])
            phi_e_hat[i, j] += dt * iota
            delta_hat[i, j] = z_hat[i, j] + iota
            delta_hat_out[i, j] = delta_hat[i, j]
            if integral:
                z_hat[i, j] += dt * sig_terms(e, g[6], g[7], g[8], 2.0 * g[4] - 1.0, 2.0 * g[5] - 1.0)


