"""TSM-TTC: nonsingular terminal sliding mode (Feng, Yu & Man 2002, Automatica 38(12), 2159-2167).

Not given in Li et al. (2023). Feng et al.'s surface and law for x1' = x2, x2' = f + b u,
written per axis on the tracking errors x_e1, x_e2:

    s = x_e1 + (1/beta) sig^(p/q)(x_e2),          1 < p/q < 2, p, q positive odd
    eta''_cmd = eta_d'' - Delta_hat - beta (q/p) sig^(2 - p/q)(x_e2) - k_lin s - k_sw sat(s/phi)
    tau = M R^T eta''_cmd

Feng et al. use k_sw sign(s); the boundary layer ``phi`` (sat) removes the chattering a
1 kHz loop would otherwise show (Slotine & Li 1991, sec. 7.3); ``k_lin s`` is the usual
proportional reaching term. No singularity: 2 - p/q > 0.
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.controllers.common import (Controller, TrackingSpec, check_controller_shapes, errors_row, force_row,
                                       saturate, sig, spow, tracking_errors)
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import SpecError, field, spec

__all__ = ["TSMSpec", "TSMGains", "TSM"]


@CONTROLLERS.register("tsm", build=lambda s, *, dt, params, n: TSM(s, dt=dt, params=params, n=n))
@spec
class TSMSpec(TrackingSpec):
    """Feng et al.'s surface and law with a boundary layer; ``p, q`` odd with 1 < p/q < 2
    (Feng et al.: 5/3)."""

    beta: float = field(1.0, unit="(m/s)^(p/q)/m", gt=0, doc="surface weight, s = x_e1 + sig^(p/q)(x_e2)/beta")
    p: int = field(5, unit="-", gt=0, odd=True, doc="numerator of the velocity exponent p/q (odd, q < p < 2 q)")
    q: int = field(3, unit="-", gt=0, odd=True, doc="denominator of the velocity exponent p/q (odd)")
    k_lin: float = field(1.0, unit="1/s", gt=0, doc="proportional reaching gain on s")
    k_sw: float = field(0.5, unit="m/s^2", ge=0, doc="switching gain on sat(s/phi)")
    phi: float = field(0.05, unit="m", gt=0, doc="boundary-layer width of sat(s/phi)")

    def check(self):
        if not self.q < self.p:
            raise SpecError("q", self.q, f"expected an odd integer < p = {self.p} (p/q > 1)")
        if not self.p < 2 * self.q:
            raise SpecError("p", self.p, f"expected an odd integer < 2 q = {2 * self.q} (p/q < 2)")


TSMGains = TSMSpec  # the former name


class TSM(Controller):
    """Memoryless; ``internals``: ``s`` ``(n, 3)``. ``compute`` runs the compiled
    :func:`tsm_kernel`; :meth:`compute_numpy` is the readable reference."""

    name = "tsm"

    def __init__(self, spec: TSMSpec = TSMSpec(), *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n, tau_max=spec.tau_max)
        self.gains = g = spec
        self.wrap_heading = spec.wrap_heading
        self.s = np.zeros((n, 3))
        self.internals = {"s": self.s}
        self._state = (self._packed(float(g.wrap_heading), g.beta, g.p / g.q, g.k_lin, g.k_sw, g.phi),
                       self.input_map.mass, self.s)

    def compute(self, t, eta, nu, ref, delta_hat):
        return self._run(tsm_kernel, eta, nu, ref, delta_hat)

    def kernel_spec(self):
        """``(tsm_kernel, (packed gains, M (n, 3, 3), s (n, 3)))``; see :class:`Controller`."""
        return tsm_kernel, self._state

    def compute_numpy(self, t, eta, nu, ref, delta_hat):
        """The same law in plain numpy (the reference the compiled kernel must match)."""
        g = self.gains
        e1, e2, cs = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
        r = g.p / g.q
        self.s[:] = e1 + sig(e2, r) / g.beta
        accel = (ref[:, 2] - delta_hat - g.beta / r * sig(e2, 2.0 - r) - g.k_lin * self.s
                 - g.k_sw * np.clip(self.s / g.phi, -1.0, 1.0))
        return saturate(self.input_map.force(cs, accel), self.tau_max)


@numba.njit(cache=True)
def _tsm_axis(e1, e2, ref_dd, delta_hat, beta, r, k_lin, k_sw, phi):
    """(s, eta''_cmd) of one axis."""
    s = e1 + spow(e2, r) / beta
    sat = min(max(s / phi, -1.0), 1.0)
    return s, ref_dd - delta_hat - beta / r * spow(e2, 2.0 - r) - k_lin * s - k_sw * sat


@numba.njit(cache=True)
def tsm_kernel(eta, nu, ref, delta_hat, dt, tau_out, p, mass, s_out):
    """Compiled :meth:`TSM.compute_numpy`; ``p`` = [tau_max x3, wrap, beta, p/q, k_lin, k_sw, phi]."""
    check_controller_shapes(eta, nu, ref, delta_hat, tau_out)
    wrap, beta, r, k_lin, k_sw, phi = p[3] != 0.0, p[4], p[5], p[6], p[7], p[8]
    for i in range(eta.shape[0]):
        c, sn, e10, e11, e12, e20, e21, e22 = errors_row(eta, nu, ref, i, wrap)
        s0, a0 = _tsm_axis(e10, e20, ref[i, 2, 0], delta_hat[i, 0], beta, r, k_lin, k_sw, phi)
        s1, a1 = _tsm_axis(e11, e21, ref[i, 2, 1], delta_hat[i, 1], beta, r, k_lin, k_sw, phi)
        s2, a2 = _tsm_axis(e12, e22, ref[i, 2, 2], delta_hat[i, 2], beta, r, k_lin, k_sw, phi)
        s_out[i, 0], s_out[i, 1], s_out[i, 2] = s0, s1, s2
        force_row(mass, i, c, sn, a0, a1, a2, p, tau_out)
