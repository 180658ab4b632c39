"""Steering programs of the standard manoeuvring trials (IMO MSC.137(76); Fossen 2021, sec. 7.x).

The body force is tau = [X, 0, N]: a surge force X from the propellers and a steering moment N
(differential thrust on a twin-screw hull; the thrusters' allocation turns it into propeller
thrusts). From ``steer_time`` the moment is +``yaw_moment``; a zig-zag reverses it each time the
heading change reaches +-``zigzag_deg`` (the "rudder" is reversed when the heading has turned as
far as the steering angle's equivalent); ``release_time`` sets N = 0 (pull-out); ``stop_time``
sets X = ``stop_force`` (0: coasting stop, < 0: crash stop); ``yaw_schedule`` rows [t, N] replace
the constant moment by one held from each t (the spiral's steps, in one run). It reads only the
heading, so it runs on planar and 6-DOF vessels alike (the vessel's actuators allocate tau).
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
    yaw_schedule: tuple[tuple[float, float], ...] | None = field(
        None, unit="s, N m", min_len=1, max_len=10_000, doc="rows [t, N]: steering moment held from t (from steer_time)")

    vessel_dynamics = ("planar_3dof", "otter_6dof")  # reads the heading only: any vessel model
    tracks_reference = False                           # an open-loop program: no reference needed


class Maneuver(Controller):
    """State: the heading at the start of steering and the zig-zag's present sign."""

    name = "maneuver"

    def __init__(self, spec: ManeuverSpec, *, dt, params, n):
        if params is None:            # a 6-DOF vessel: the program needs no hull parameters
            self.dt, self.n, self.tau_max, self._tau = float(dt), int(n), None, np.zeros((n, 3))
        else:
            super().__init__(dt=dt, params=params, n=n)
        self.spec = spec
        rows = np.array(spec.yaw_schedule if spec.yaw_schedule is not None else [(0.0, spec.yaw_moment)], dtype=float)
        self._times, self._moments = rows[:, 0], rows[:, 1]
        self.psi0 = np.zeros(n)
        self.sign = np.ones(n)
        self.internals = {"steer_sign": self.sign}

    def reset(self, t, eta, nu, ref) -> None:
        self.psi0[:] = np.asarray(eta, float).reshape(self.n, 3)[:, 2]
        self.sign[:] = 1.0

    def compute(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        s = self.spec
        eta = np.asarray(eta, float).reshape(self.n, 3)
        t = t + 0.5 * self.dt         # a program time acts at the control instant nearest to it
        steering = t >= s.steer_time and (s.release_time is None or t < s.release_time)
        if t < s.steer_time:
            self.psi0[:] = eta[:, 2]
        if s.zigzag_deg is not None and steering:
            change = eta[:, 2] - self.psi0
            limit = np.deg2rad(s.zigzag_deg)
            self.sign[:] = np.where(change >= limit, -1.0, np.where(change <= -limit, 1.0, self.sign))
        self._tau[:, 0] = s.stop_force if (s.stop_time is not None and t >= s.stop_time) else s.surge_force
        self._tau[:, 1] = 0.0
        moment = self._moments[max(0, np.searchsorted(self._times, t, side="right") - 1)]
        self._tau[:, 2] = self.sign * moment if steering else 0.0
        return self._tau
