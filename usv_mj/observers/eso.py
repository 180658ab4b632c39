"""Linear extended state observer (``eso``) on the measured velocity x2 = eta'.

Gao (2003), "Scaling and bandwidth-parameterization based controller tuning", ACC; Han (2009),
IEEE TIE 56(3):

    x2_hat' = R M^-1 tau + z_hat + 2 w0 (x2 - x2_hat),    z_hat' = w0^2 (x2 - x2_hat),

with Delta_hat = z_hat (discretised as :mod:`usv_mj.observers.common` says).
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.observers.common import Observer, check_observer_shapes, measure_row, pick
from usv_mj.registry import OBSERVERS
from usv_mj.specs import field, spec

__all__ = ["ESOSpec", "ESOGains", "ESO", "eso_kernel"]


@OBSERVERS.register("eso", build=lambda s, *, dt, params, n: ESO(s, dt=dt, params=params, n=n))
@spec
class ESOSpec:
    """The linear ESO's bandwidth (Gao 2003): observer gains 2 omega0 and omega0^2."""

    omega0: float = field(20.0, unit="rad/s", gt=0, doc="observer bandwidth")


ESOGains = ESOSpec  # the former name


class ESO(Observer):
    """Linear ESO on x2 = eta'; state x2_hat, z_hat ``(n, 3)``."""

    name = "eso"

    def __init__(self, gains: ESOSpec = ESOSpec(), *, dt, params, n):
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
    check_observer_shapes(eta, nu, tau_applied, delta_hat_out, delta_hat)
    w = g[0]
    for i in range(eta.shape[0]):
        x0, x1, x2, acc0, acc1, acc2 = measure_row(eta, nu, tau_applied, mass_inv, cs, cs_prev, i)
        for j in range(3):
            x2_hat[i, j] += dt * (pick(j, acc0, acc1, acc2) + delta_hat[i, j])
            e = pick(j, x0, x1, x2) - x2_hat[i, j]
            x2_hat[i, j] += dt * 2 * w * e
            delta_hat[i, j] += dt * w * w * e
            delta_hat_out[i, j] = delta_hat[i, j]
