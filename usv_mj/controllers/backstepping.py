"""Backstepping-TTC: integrator backstepping on the paper's second-order form.

Not given in Li et al. (2023); the standard MIMO ship form of Fossen & Strand (1999), "Tutorial
on nonlinear backstepping: applications to ship control", Modeling, Identification and Control
20(2), 83-135, and Fossen (2021), Handbook of Marine Craft Hydrodynamics and Motion Control,
2nd ed., the backstepping design of the motion-control chapter (Krstic, Kanellakopoulos &
Kokotovic 1995, ch. 2). With x1 = eta, x2 = eta':

    z1 = x1 - eta_d,              alpha = eta_d' - K1 z1        (virtual control)
    z2 = x2 - alpha = x_e2 + K1 z1
    eta''_cmd = eta_d'' - K1 x_e2 - z1 - K2 z2 - Delta_hat
    tau = M R^T eta''_cmd

so that V = (z1^T z1 + z2^T z2)/2 has V' = -z1^T K1 z1 - z2^T K2 z2 + z2^T (Delta - Delta_hat).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usv_mj.controllers.common import Controller, check_positive, saturate, tracking_errors

__all__ = ["BacksteppingGains", "Backstepping"]


@dataclass(frozen=True, kw_only=True)
class BacksteppingGains:
    """Diagonal gains K1 = k1 I [1/s] and K2 = k2 I [1/s] (not in the paper; chosen so the
    error poles of the undisturbed loop, roots of s^2 + (k1 + k2) s + (1 + k1 k2), sit near
    the FTFISM's linear part: k1 = 1, k2 = 2 gives s = -1.5 +- 1.32 j)."""

    k1: float = 1.0
    k2: float = 2.0

    def __post_init__(self):
        check_positive(self, "k1", "k2")


class Backstepping(Controller):
    """Memoryless; ``internals``: ``z2`` ``(n, 3)``."""

    name = "backstepping"

    def __init__(self, gains: BacksteppingGains = BacksteppingGains(), *, dt, params, n,
                 tau_max=None, wrap_heading=True):
        super().__init__(dt=dt, params=params, n=n, tau_max=tau_max)
        self.gains, self.wrap_heading = gains, wrap_heading
        self.z2 = np.zeros((n, 3))
        self.internals = {"z2": self.z2}

    def compute(self, t, eta, nu, ref, delta_hat):
        g = self.gains
        z1, e2, cs = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
        self.z2[:] = e2 + g.k1 * z1
        accel = ref[:, 2] - g.k1 * e2 - z1 - g.k2 * self.z2 - delta_hat
        return saturate(self.input_map.force(cs, accel), self.tau_max)
