"""Steering programs of the standard manoeuvring trials (IMO MSC.137(76); Fossen 2021, sec. 7.x).

The body force is tau = [X, 0, N]: a surge force X from the propellers and a steering moment N
(differential thrust on a twin-screw hull; the thrusters' allocation turns it into propeller
thrusts). From ``steer_time`` the moment is +``yaw_moment``; a zig-zag reverses it each time the
heading change reaches +-``zigzag_deg`` (the "rudder" is reversed when the heading has turned as
far as the steering angle's equivalent); ``release_time`` sets N = 0 (pull-out); ``stop_time``
sets X = ``stop_force`` (0: coasting stop, < 0: crash stop).
"""
from __future__ import annotations

import numpy as np

from usv_mj.controllers.common import Controller
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import field, spec

__all__ = ["ManeuverSpec", "Maneuver"]


@CONTROLLERS.register("maneuver", build=lambda s, *, dt, params, n: Maneuver(s, dt=dt, params=params, n=n))
@spec
class ManeuverSpec:
    """An open-loop steering program for a manoeuvring trial (module docstring)."""

    surge_force: float = field(unit="N", doc="propeller surge force X during the trial")
    yaw_moment: float = field(0.0, unit="N m", doc="steering moment N (> 0 turns to port)")
    steer_time: float = field(0.0, unit="s", ge=0, doc="time the steering moment is applied")
    zigzag_deg: float | None = field(None, unit="deg", gt=0, doc="reverse the moment at this heading change")
    release_time: float | None = field(None, unit="s", ge=0, doc="steering back to zero (pull-out)")
    stop_time: float | None = field(None, unit="s", ge=0, doc="surge force changes to stop_force")
    stop_force: float = field(0.0, unit="N", doc="surge force after stop_time (< 0: crash stop)")


class Maneuver(Controller):
    """State: the heading at the start of steering and the zig-zag's present sign."""

    name = "maneuver"

    def __init__(self, spec: ManeuverSpec, *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n)
        self.spec = spec
        self.psi0 = np.zeros(n)
        self.sign = np.ones(n)
        self.internals = {"steer_sign": self.sign}

    def reset(self, t, eta, nu, ref) -> None:
        self.psi0[:] = np.asarray(eta, float).reshape(self.n, 3)[:, 2]
        self.sign[:] = 1.0

    def compute(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        s = self.spec
        eta = np.asarray(eta, float).reshape(self.n, 3)
        steering = t >= s.steer_time and (s.release_time is None or t < s.release_time)
        if t < s.steer_time:
            self.psi0[:] = eta[:, 2]
        if s.zigzag_deg is not None and steering:
            change = eta[:, 2] - self.psi0
            limit = np.deg2rad(s.zigzag_deg)
            self.sign[:] = np.where(change >= limit, -1.0, np.where(change <= -limit, 1.0, self.sign))
        self._tau[:, 0] = s.stop_force if (s.stop_time is not None and t >= s.stop_time) else s.surge_force
        self._tau[:, 1] = 0.0
        self._tau[:, 2] = self.sign * s.yaw_moment if steering else 0.0
        return self._tau
