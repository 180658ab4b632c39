"""PID baseline, computed-torque form: a PID on the world-frame error mapped through M R^T.

    eta''_cmd = ff * eta_d'' - Delta_hat - Kp x_e1 - Ki int(x_e1) - Kd x_e2,   tau = M R^T eta''_cmd

(Fossen 2021, sec. 15.1, PID with acceleration feedforward; gains per unit mass, so the same
numbers suit any hull). ``open_loop`` applies a constant body force.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usv_mj.controllers.common import Controller, check_positive, saturate, tracking_errors

__all__ = ["PIDGains", "PID", "OpenLoop"]


@dataclass(frozen=True, kw_only=True)
class PIDGains:
    """``kp`` [1/s^2], ``ki`` [1/s^3], ``kd`` [1/s]; default: the triple pole s = -1 rad/s
    (kp = 3, ki = 1, kd = 3). ``feedforward``: include eta_d''."""

    kp: float = 3.0
    ki: float = 1.0
    kd: float = 3.0
    feedforward: bool = True

    def __post_init__(self):
        check_positive(self, "kp", "kd")
        check_positive(self, "ki", allow_zero=True)


class PID(Controller):
    """State: the error integral ``(n, 3)``; ``internals``: ``integral``."""

    name = "pid"

    def __init__(self, gains: PIDGains = PIDGains(), *, dt, params, n, tau_max=None, wrap_heading=True):
        super().__init__(dt=dt, params=params, n=n, tau_max=tau_max)
        self.gains, self.wrap_heading = gains, wrap_heading
        self.integral = np.zeros((n, 3))
        self.internals = {"integral": self.integral}

    def reset(self, t, eta, nu, ref):
        self.integral[:] = 0.0

    def compute(self, t, eta, nu, ref, delta_hat):
        g = self.gains
        e1, e2, cs = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
        accel = (ref[:, 2] if g.feedforward else 0.0) - delta_hat - g.kp * e1 - g.ki * self.integral - g.kd * e2
        self.integral += self.dt * e1
        return saturate(self.input_map.force(cs, accel), self.tau_max)


class OpenLoop(Controller):
    """tau = constant ``tau`` [N, N, N m] (broadcast to ``(n, 3)``), ignoring the reference."""

    name = "open_loop"

    def __init__(self, tau, *, dt, params, n, tau_max=None):
        super().__init__(dt=dt, params=params, n=n, tau_max=tau_max)
        tau = np.asarray(tau, dtype=float)
        if tau.shape not in ((3,), (n, 3)) or not np.all(np.isfinite(tau)):
            raise ValueError(f"controller.tau = {tau.tolist()!r}: expected 3 finite numbers or an (n, 3) array")
        self.tau = np.broadcast_to(tau, (n, 3)).copy()

    def compute(self, t, eta, nu, ref, delta_hat):
        return saturate(self.tau.copy(), self.tau_max)
