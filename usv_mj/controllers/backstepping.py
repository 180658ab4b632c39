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

import numba
import numpy as np

from usv_mj.controllers.common import (Controller, TrackingSpec, check_controller_shapes, errors_row, force_row,
                                       saturate, tracking_errors)
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import field, spec

__all__ = ["BacksteppingSpec", "BacksteppingGains", "Backstepping"]


@CONTROLLERS.register("backstepping",
                      build=lambda s, *, dt, params, n: Backstepping(s, dt=dt, params=params, n=n))
@spec
class BacksteppingSpec(TrackingSpec):
    """Diagonal gains K1 = k1 I and K2 = k2 I (not in the paper; chosen so the error poles of
    the undisturbed loop, roots of s^2 + (k1 + k2) s + (1 + k1 k2), sit near the FTFISM's
    linear part: k1 = 1, k2 = 2 gives s = -1.5 +- 1.32 j)."""

    k1: float = field(1.0, unit="1/s", gt=0, doc="virtual-control gain, alpha = eta_d' - k1 z1")
    k2: float = field(2.0, unit="1/s", gt=0, doc="gain on z2 = x_e2 + k1 z1")


BacksteppingGains = BacksteppingSpec  # the former name


class Backstepping(Controller):
    """Memoryless; ``internals``: ``z2`` ``(n, 3)``. ``compute`` runs the compiled
    :func:`backstepping_kernel`; :meth:`compute_numpy` is the readable reference."""

    name = "backstepping"

    def __init__(self, spec: BacksteppingSpec = BacksteppingSpec(), *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n, tau_max=spec.tau_max)
        self.gains, self.wrap_heading = spec, spec.wrap_heading
        self.z2 = np.zeros((n, 3))
        self.internals = {"z2": self.z2}
        self._state = (self._packed(float(spec.wrap_heading), spec.k1, spec.k2), self.input_map.mass, self.z2)

    def compute(self, t, eta, nu, ref, delta_hat):
        return self._run(backstepping_kernel, eta, nu, ref, delta_hat)

    def kernel_spec(self):
        """``(backstepping_kernel, (packed gains, M (n, 3, 3), z2 (n, 3)))``; see :class:`Controller`."""
        return backstepping_kernel, self._state

    def compute_numpy(self, t, eta, nu, ref, delta_hat):
        """The same law in plain numpy (the reference the compiled kernel must match)."""
        g = self.gains
        z1, e2, cs = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
        self.z2[:] = e2 + g.k1 * z1
        accel = ref[:, 2] - g.k1 * e2 - z1 - g.k2 * self.z2 - delta_hat
        return saturate(self.input_map.force(cs, accel), self.tau_max)


@numba.njit(cache=True)
def backstepping_kernel(eta, nu, ref, delta_hat, dt, tau_out, p, mass, z2):
    """Compiled :meth:`Backstepping.compute_numpy`; ``p`` = [tau_max x3, wrap, k1, k2]."""
    check_controller_shapes(eta, nu, ref, delta_hat, tau_out)
    wrap, k1, k2 = p[3] != 0.0, p[4], p[5]
    for i in range(eta.shape[0]):
        c, s, z10, z11, z12, e20, e21, e22 = errors_row(eta, nu, ref, i, wrap)
        z20 = e20 + k1 * z10
        z21 = e21 + k1 * z11
        z22 = e22 + k1 * z12
        z2[i, 0], z2[i, 1], z2[i, 2] = z20, z21, z22
        a0 = ref[i, 2, 0] - k1 * e20 - z10 - k2 * z20 - delta_hat[i, 0]
        a1 = ref[i, 2, 1] - k1 * e21 - z11 - k2 * z21 - delta_hat[i, 1]
        a2 = ref[i, 2, 2] - k1 * e22 - z12 - k2 * z22 - delta_hat[i, 2]
        force_row(mass, i, c, s, a0, a1, a2, p, tau_out)
