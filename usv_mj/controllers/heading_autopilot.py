"""Fossen's Otter heading autopilot: PID by pole placement with a 3rd-order reference model.

As ``otter.headingAutopilot`` with ``control.PIDpolePlacement``, ``guidance.refModel3`` and
``otter.controlAllocation`` of Fossen's PythonVehicleSimulator (Fossen 2021, Sec. 15.3 and
12.2; eqs. 12.97-12.103 for the gains). Discrete, at the control period h:

    Kp = m w_n^2 - k,  Kd = 2 zeta w_n m - d,  Ki = (w_n / 10) Kp       (m = T / K, d = 1 / K, k = 0)
    tau_N = -Kp ssa(psi - psi_d) - Kd (r - r_d) - Ki z,    z <- z + h ssa(psi - psi_d)
    j_d = w_d^3 (psi_ref - psi_d) - (2 zeta_d + 1) w_d^2 r_d - (2 zeta_d + 1) w_d a_d   (forward Euler,
          then |r_d| <= r_max)
    [n1, n2] = sign(u) sqrt(|u|),  u = B^-1 [tau_X, tau_N],  B = k_pos [[1, 1], [-l1, -l2]]

Fossen's code takes psi - psi_d without ssa (its docstring writes ssa); they agree while the
heading error stays inside (-pi, pi]. Frames: NED heading psi, FRD yaw rate r, tau_N about +z down.
Pure numpy; the law maps one vessel's (psi, r) to the two propeller commands [rad/s].

Controller kind ``heading_autopilot`` (:class:`HeadingAutopilotController`): the same law in the
loop's calling convention. It sees the planar world frame (z up, body FLU: psi = -yaw, r = -r_FLU)
and returns tau = [tau_X, 0, -tau_N] (N about z up), which the vessel's ``propellers`` actuators
allocate as above (``usv_mj.actuation.PropellerAllocation``, ``astern = "k_pos"``: Fossen's
commands exactly). Set-points ``headings`` = rows [t [s], heading [deg]] in the world frame
(counterclockwise from x, as every angle of a scenario), held from t: psi_ref = -heading.
"""
from __future__ import annotations

import math

import numpy as np

from usv_mj.controllers.propeller_schedule import check_times, row_at
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import field, spec

__all__ = ["HeadingAutopilotSpec", "HeadingAutopilot", "HeadingAutopilotControllerSpec",
           "HeadingAutopilotController", "ssa"]


@spec
class HeadingAutopilotSpec:
    """Fossen's Otter heading autopilot: its gains and design model (numbers: otter.py); the
    controller kind's spec adds its set-points (:class:`HeadingAutopilotControllerSpec`)."""

    tau_X: float = field(120.0, unit="N", doc="surge force, the pilot's input")
    w_n: float = field(2.5, unit="rad/s", gt=0, doc="closed-loop natural frequency (pole placement)")
    zeta: float = field(1.0, unit="-", gt=0, doc="closed-loop relative damping")
    w_d: float = field(0.5, unit="rad/s", gt=0, doc="reference-model natural frequency")
    zeta_d: float = field(1.0, unit="-", gt=0, doc="reference-model relative damping")
    r_max_deg: float = field(10.0, unit="deg/s", gt=0, doc="reference-model yaw-rate limit")
    m: float = field(41.4, unit="kg m^2", gt=0, doc="yaw inertia incl. added mass of the design model (T/K)")
    T: float = field(1.0, unit="s", gt=0, doc="yaw time constant of the design model (d = m / T)")


def ssa(angle: float) -> float:
    """The smallest signed angle, in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class HeadingAutopilot:
    """One Otter's heading autopilot; :meth:`update` is called once per control period ``dt``."""

    def __init__(self, spec: HeadingAutopilotSpec, *, dt: float, k_pos: float, l1: float, l2: float,
                 heading_deg: float = 0.0):
        """``heading_deg``: the set-point psi_ref [deg] (NED, clockwise from north); writable as
        ``psi_ref`` [rad] between updates."""
        self.spec, self.dt = spec, dt
        d = spec.m / spec.T
        self.Kp = spec.m * spec.w_n ** 2
        self.Kd = 2.0 * spec.zeta * spec.w_n * spec.m - d
        self.Ki = spec.w_n / 10.0 * self.Kp
        self.B_inv = np.linalg.inv(k_pos * np.array([[1.0, 1.0], [-l1, -l2]]))
        self.psi_ref, self.r_max = math.radians(heading_deg), math.radians(spec.r_max_deg)
        self.reset(0.0)

    def reset(self, psi0: float) -> None:
        """Integral state zero; the reference model starts at the measured heading ``psi0``, at rest."""
        self.z, self.psi_d, self.r_d, self.a_d = 0.0, psi0, 0.0, 0.0

    def update(self, psi: float, r: float) -> np.ndarray:
        """[n1, n2] [rad/s] from the NED heading ``psi`` [rad] and the yaw rate ``r`` [rad/s]."""
        u = self.B_inv @ np.array([self.spec.tau_X, self.moment(psi, r)])
        return np.sign(u) * np.sqrt(np.abs(u))

    def moment(self, psi: float, r: float) -> float:
        """tau_N [N m] (FRD) from the NED heading ``psi`` [rad] and the yaw rate ``r`` [rad/s];
        advances the integral and the reference model by one period."""
        s, h = self.spec, self.dt
        e_psi, e_r = ssa(psi - self.psi_d), r - self.r_d
        tau_N = -self.Kp * e_psi - self.Kd * e_r - self.Ki * self.z
        self.z += h * e_psi
        j_d = (s.w_d ** 3 * (self.psi_ref - self.psi_d) - (2 * s.zeta_d + 1) * s.w_d ** 2 * self.r_d
               - (2 * s.zeta_d + 1) * s.w_d * self.a_d)
        self.psi_d += h * self.r_d
        self.r_d += h * self.a_d
        self.a_d += h * j_d
        self.r_d = min(max(self.r_d, -self.r_max), self.r_max)
        return tau_N


def _build(s, *, dt, params, n):
    return HeadingAutopilotController(s, dt=dt, n=n)


@CONTROLLERS.register("heading_autopilot", build=_build)
@spec
class HeadingAutopilotControllerSpec(HeadingAutopilotSpec):
    """Fossen's Otter heading autopilot (PID pole placement + 3rd-order reference model), tau = [X, 0, N]:
    the law's gains (:class:`HeadingAutopilotSpec`) and the set-points ``headings``."""

    vessel_dynamics = ("planar_3dof", "otter_6dof")  # the vessel models this kind runs on
    tracks_reference = False                   # its set-points are its own (no reference needed)
    headings: tuple[tuple[float, float], ...] = field(
        unit="s, deg", min_len=1, max_len=10_000,
        doc="rows [t, heading]: set-point held from t; heading counterclockwise from x (world, z up)")

    def check(self) -> None:
        check_times(self.headings, "headings")


class HeadingAutopilotController:
    """One :class:`HeadingAutopilot` per vessel of the group; ``compute`` -> tau (n, 3) [N, N, N m]
    in the planar world frame (module docstring). ``internals``: ``psi_d`` (world) and ``r_d``."""

    name = "heading_autopilot"
    commands = "tau"

    def __init__(self, spec: HeadingAutopilotControllerSpec, *, dt: float, n: int):
        self.dt, self.n, self.spec = float(dt), int(n), spec
        # k_pos, l1, l2 only enter the law's own allocation (update), not moment(): the propellers allocate.
        self.laws = [HeadingAutopilot(spec, dt=dt, k_pos=1.0, l1=-1.0, l2=1.0, heading_deg=-spec.headings[0][1])
                     for _ in range(n)]
        self.times = np.array([row[0] for row in spec.headings])
        self.psi_refs = np.array([-math.radians(row[1]) for row in spec.headings])
        self._tau = np.zeros((n, 3))
        self.internals = {"psi_d": np.zeros(n), "r_d": np.zeros(n)}

    def reset(self, t, eta, nu, ref) -> None:
        eta = np.asarray(eta, dtype=float).reshape(self.n, 3)
        for law, yaw in zip(self.laws, eta[:, 2]):
            law.reset(-float(yaw))

    def compute(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        eta, nu = np.asarray(eta, dtype=float).reshape(self.n, 3), np.asarray(nu, dtype=float).reshape(self.n, 3)
        psi_ref = self.psi_refs[row_at(self.times, t)]
        for i, law in enumerate(self.laws):
            law.psi_ref = psi_ref
            self._tau[i] = (self.spec.tau_X, 0.0, -law.moment(-float(eta[i, 2]), -float(nu[i, 2])))
            self.internals["psi_d"][i], self.internals["r_d"][i] = -law.psi_d, -law.r_d
        return self._tau
