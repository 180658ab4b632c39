"""PID baseline, computed-torque form: a PID on the world-frame error mapped through M R^T.

    eta''_cmd = ff * eta_d'' - Delta_hat - Kp x_e1 - Ki int(x_e1) - Kd x_e2,   tau = M R^T eta''_cmd

(Fossen 2021, sec. 15.1, PID with acceleration feedforward; gains per unit mass, so the same
numbers suit any hull).
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.controllers.common import (Controller, TrackingSpec, check_controller_shapes, errors_row, force_row,
                                       saturate, tracking_errors)
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import field, spec

__all__ = ["PIDSpec", "PIDGains", "PID"]


@CONTROLLERS.register("pid", build=lambda s, *, dt, params, n: PID(s, dt=dt, params=params, n=n))
@spec
class PIDSpec(TrackingSpec):
    """PID gains per unit mass; default: the triple pole s = -1 rad/s (kp = 3, ki = 1, kd = 3)."""

    kp: float = field(3.0, unit="1/s^2", gt=0, doc="proportional gain on x_e1")
    ki: float = field(1.0, unit="1/s^3", ge=0, doc="integral gain on int(x_e1)")
    kd: float = field(3.0, unit="1/s", gt=0, doc="derivative gain on x_e2")
    feedforward: bool = field(True, doc="add the reference acceleration eta_d''")


PIDGains = PIDSpec  # the former name


class PID(Controller):
    """State: the error integral ``(n, 3)``; ``internals``: ``integral``. ``compute`` runs the
    compiled :func:`pid_kernel`; :meth:`compute_numpy` is the readable reference."""

    name = "pid"

    def __init__(self, spec: PIDSpec = PIDSpec(), *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n, tau_max=spec.tau_max)
        self.gains = g = spec
        self.wrap_heading = spec.wrap_heading
        self.integral = np.zeros((n, 3))
        self.internals = {"integral": self.integral}
        self._state = (self._packed(float(g.wrap_heading), g.kp, g.ki, g.kd, float(g.feedforward)),
                       self.input_map.mass, self.integral)

    def reset(self, t, eta, nu, ref):
        self.integral[:] = 0.0

    def compute(self, t, eta, nu, ref, delta_hat):
        return self._run(pid_kernel, eta, nu, ref, delta_hat)

    def kernel_spec(self):
        """``(pid_kernel, (packed gains, M (n, 3, 3), integral (n, 3)))``; see :class:`Controller`."""
        return pid_kernel, self._state

    def compute_numpy(self, t, eta, nu, ref, delta_hat):
        """The same law in plain numpy (the reference the compiled kernel must match)."""
        g = self.gains
        e1, e2, cs = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
        accel = (ref[:, 2] if g.feedforward else 0.0) - delta_hat - g.kp * e1 - g.ki * self.integral - g.kd * e2
        self.integral += self.dt * e1
        return saturate(self.input_map.force(cs, accel), self.tau_max)


@numba.njit(cache=True)
def pid_kernel(eta, nu, ref, delta_hat, dt, tau_out, p, mass, integral):
    """Compiled :meth:`PID.compute_numpy`; ``p`` = [tau_max x3, wrap, kp, ki, kd, feedforward]."""
    check_controller_shapes(eta, nu, ref, delta_hat, tau_out)
    wrap, kp, ki, kd, ff = p[3] != 0.0, p[4], p[5], p[6], p[7] != 0.0
    for i in range(eta.shape[0]):
        c, s, e10, e11, e12, e20, e21, e22 = errors_row(eta, nu, ref, i, wrap)
        a0 = (ref[i, 2, 0] if ff else 0.0) - delta_hat[i, 0] - kp * e10 - ki * integral[i, 0] - kd * e20
        a1 = (ref[i, 2, 1] if ff else 0.0) - delta_hat[i, 1] - kp * e11 - ki * integral[i, 1] - kd * e21
        a2 = (ref[i, 2, 2] if ff else 0.0) - delta_hat[i, 2] - kp * e12 - ki * integral[i, 2] - kd * e22
        integral[i, 0] += dt * e10
        integral[i, 1] += dt * e11
        integral[i, 2] += dt * e12
        force_row(mass, i, c, s, a0, a1, a2, p, tau_out)
