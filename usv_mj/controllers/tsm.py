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

from dataclasses import dataclass

import numpy as np

from usv_mj.controllers.common import (Controller, check_odd_pair, check_positive, saturate, sig,
                                       tracking_errors)

__all__ = ["TSMGains", "TSM"]


@dataclass(frozen=True, kw_only=True)
class TSMGains:
    """``beta`` [s^(p/q - 1)... per unit], ``p, q`` odd with 1 < p/q < 2 (Feng et al.: 5/3),
    ``k_lin`` [1/s], ``k_sw`` [m/s^2], ``phi`` boundary-layer width [m]."""

    beta: float = 1.0
    p: int = 5
    q: int = 3
    k_lin: float = 1.0
    k_sw: float = 0.5
    phi: float = 0.05

    def __post_init__(self):
        check_positive(self, "beta", "k_lin", "phi")
        check_positive(self, "k_sw", allow_zero=True)
        check_odd_pair(self, "q", "p")
        if not self.p < 2 * self.q:
            raise ValueError(f"TSMGains: p/q = {self.p}/{self.q}: expected 1 < p/q < 2")


class TSM(Controller):
    """Memoryless; ``internals``: ``s`` ``(n, 3)``."""

    name = "tsm"

    def __init__(self, gains: TSMGains = TSMGains(), *, dt, params, n, tau_max=None, wrap_heading=True):
        super().__init__(dt=dt, params=params, n=n, tau_max=tau_max)
        self.gains, self.wrap_heading = gains, wrap_heading
        self.s = np.zeros((n, 3))
        self.internals = {"s": self.s}

    def compute(self, t, eta, nu, ref, delta_hat):
        g = self.gains
        e1, e2, cs = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
        r = g.p / g.q
        self.s[:] = e1 + sig(e2, r) / g.beta
        accel = (ref[:, 2] - delta_hat - g.beta / r * sig(e2, 2.0 - r) - g.k_lin * self.s
                 - g.k_sw * np.clip(self.s / g.phi, -1.0, 1.0))
        return saturate(self.input_map.force(cs, accel), self.tau_max)
