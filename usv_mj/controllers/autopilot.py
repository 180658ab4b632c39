"""Heading autopilot and surge-speed controller for underactuated hulls (Fossen 2021, ch. 15.3).

Yaw, with m = 1 / (M^-1)_33 [kg m^2] (the yaw inertia seen through the sway coupling) and the
linear yaw damping d = -N_r [kg m^2/s], is m r' + d r = N. PID pole placement at natural
frequency w_n and damping ratio zeta (Fossen 2021, Algorithm 15.1):

    K_p = m w_n^2,   K_d = 2 zeta w_n m - d,   K_i = (w_n / 10) K_p

    N = m a_d + d r_d - K_p psi~ - K_d r~ - K_i int(psi~) + N_nl - [M R^T Delta_hat]_3

with psi~ = wrap(psi - psi_d), r~ = r - r_d and N_nl = [(C(nu) + D(nu)) nu]_3 - d r the Coriolis
(Munk) moment and the rest of the damping, cancelled at the measured velocities, so the error closes m psi~'' + 2 zeta w_n m psi~' + K_p psi~ = 0
(without the integral): a heading step overshoots by exp(-pi zeta / sqrt(1 - zeta^2)). K_d < 0 is
allowed: the hull's own damping already exceeds what the poles ask for.

Design model with the real actuator (:func:`design_step`): the thrusters lag the command, the
shaft speed first order with time constant T_n (:class:`usv_mj.actuation.PropellerDynamics`,
advanced once per control period h and held), linearised in thrust as N_k = a N_(k-1) + (1 - a)
N_c,k with a = exp(-h / T_n), and the yaw m r' + d r = N integrated exactly over each period
(zero-order hold). The closed loop is then of third order (plus the sample delay), its step
overshoots more than the second-order formula says (CyberShip II, zeta 0.5, w_n 0.5, T_n 0.1 s,
h 20 ms: 18.75 % against 16.30 %); the gains stay those of the second-order placement.

psi_d, r_d, a_d come from a third-order reference model driven by the guidance's heading psi_r
(Fossen 2021, eq. 15.149), its rate clipped to r_max:

    a_d' = w_r^3 wrap(psi_r - psi_d) - (2 zeta_r + 1) w_r^2 r_d - (2 zeta_r + 1) w_r a_d

Surge, m_u = M_11: X = m_u (u_d' - 2 l ~u - l^2 int(~u)) + [(C(nu) + D(nu)) nu]_1 -
[M R^T Delta_hat]_1, u_d low-pass filtered (time constant T_u) from the reference speed
|eta_d'[0:2]|. [X, 0, N] is allocated on the vessel's thrusters (:class:`ThrustAllocator`,
box-constrained least squares); the law returns what the thrusters can give, tau = B f, and
stops each integral while its axis saturates (conditional integration, anti-windup).
"""
from __future__ import annotations

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj import vessels
from usv_mj.actuation import ThrustAllocator
from usv_mj.controllers.common import Controller, InputMap, wrap_angle
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import field, spec

__all__ = ["AutopilotSpec", "HeadingAutopilot", "autopilot_gains", "design_step", "design_overshoot"]

_SATURATED = 1e-6  # N, N m: an axis whose allocated force differs this much from the command saturates


@CONTROLLERS.register("autopilot", build=lambda s, *, dt, params, n: HeadingAutopilot(s, dt=dt, params=params, n=n))
@spec
class AutopilotSpec:
    """Heading autopilot (PID pole placement + reference model) and surge PI on the real thrusters."""

    omega_n: float = field(0.5, unit="rad/s", gt=0, doc="natural frequency w_n of the heading loop")
    zeta: float = field(0.8, unit="-", gt=0, lt=1, doc="damping ratio of the heading loop (< 1)")
    integral: bool = field(True, doc="heading integral K_i = (w_n/10) K_p")
    reference_model: bool = field(True, doc="filter psi_r by the third-order reference model; false: a step")
    omega_ref: float = field(1.0, unit="rad/s", gt=0, doc="natural frequency w_r of the reference model")
    zeta_ref: float = field(1.0, unit="-", gt=0, doc="damping ratio of the reference model")
    r_max: float = field(0.2, unit="rad/s", gt=0, doc="rate limit of the reference model")
    surge_bandwidth: float = field(0.5, unit="rad/s", gt=0, doc="double pole l of the surge PI")
    surge_filter: float = field(2.0, unit="s", gt=0, doc="time constant T_u of the desired-speed filter")
    speed: float | None = field(None, unit="m/s", doc="fixed desired surge speed; none: the reference's speed")
    feedforward: bool = field(True, doc="subtract the observer's Delta_hat (disturbance feed-forward)")
    vessel: str = field("cybership2", unit="-", doc="registered vessel whose thrusters allocate [X, 0, N]")
    layout: str | None = field("underactuated", unit="-", doc="its thruster layout (vessel.toml); none: its first")


def autopilot_gains(m, d, omega_n, zeta, integral=True):
    """(K_p, K_d, K_i) of the pole placement (module docstring), arrays like ``m`` and ``d``."""
    kp = m * omega_n ** 2
    return kp, 2.0 * zeta * omega_n * m - d, (omega_n / 10.0) * kp if integral else 0.0 * kp


def design_step(m, d, omega_n, zeta, step, *, time_constant=0.0, period=0.02, duration=40.0):
    """Heading [rad] at the control instants of the design model (module docstring) under the PD
    pole placement (no integral, no reference model) after a heading step ``step`` [rad]:
    yaw inertia ``m`` [kg m^2], damping ``d`` [kg m^2/s], thrust lag ``time_constant`` [s] (0: none),
    control ``period`` [s]. Exact discretisation (matrix exponential); no simulator involved."""
    from scipy.linalg import expm
    kp, kd, _ = autopilot_gains(m, d, omega_n, zeta, integral=False)
    e = expm(np.array([[0.0, 1.0, 0.0], [0.0, -d / m, 1.0 / m], [0.0, 0.0, 0.0]]) * period)
    a = np.exp(-period / time_constant) if time_constant > 0 else 0.0
    x, thrust = np.zeros(2), 0.0
    out = np.empty(int(round(duration / period)) + 1)
    out[0] = 0.0
    for k in range(1, out.size):
        thrust = a * thrust + (1.0 - a) * (-kp * (x[0] - step) - kd * x[1])
        x = e[:2, :2] @ x + e[:2, 2] * thrust
        out[k] = x[0]
    return out


def design_overshoot(m, d, omega_n, zeta, step, **model) -> float:
    """(max psi - step) / step of :func:`design_step` [-]."""
    return float((design_step(m, d, omega_n, zeta, step, **model).max() - step) / step)


class HeadingAutopilot(Controller):
    """State: reference model (psi_d, r_d, a_d), filtered u_d, the heading and surge integrals.
    ``internals``: ``psi_d``, ``r_d``, ``u_d``, ``saturated`` (1 where an axis saturated)."""

    name = "autopilot"

    def __init__(self, spec: AutopilotSpec = AutopilotSpec(), *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n)
        self.spec = s = spec
        mass = np.broadcast_to(hd.mass_matrix(params), (n, 3, 3))
        self.m_psi = 1.0 / np.linalg.inv(mass)[:, 2, 2]
        self.m_u = mass[:, 0, 0].copy()
        self.params = params
        d_r = -np.broadcast_to(np.asarray(params.N_r, dtype=float), (n,))
        self.kp, self.kd, self.ki = autopilot_gains(self.m_psi, d_r, s.omega_n, s.zeta, s.integral)
        self.d_r = d_r
        self.input_map = InputMap(params)
        self.allocator = ThrustAllocator(vessels.get(s.vessel).layout(s.layout))
        self.ref = np.zeros((n, 3))   # psi_d, r_d, a_d
        self.u_d = np.zeros(n)
        self.int_psi, self.int_u = np.zeros(n), np.zeros(n)
        self.internals = {"psi_d": np.zeros(n), "r_d": np.zeros(n), "u_d": np.zeros(n), "saturated": np.zeros((n, 2))}

    def reset(self, t, eta, nu, ref) -> None:
        eta, nu = np.asarray(eta, float).reshape(self.n, 3), np.asarray(nu, float).reshape(self.n, 3)
        self.ref[:] = 0.0
        self.ref[:, 0] = eta[:, 2] if self.spec.reference_model else np.asarray(ref)[:, 0, 2]
        self.u_d[:] = nu[:, 0]
        self.int_psi[:] = 0.0
        self.int_u[:] = 0.0

    def _reference(self, psi_r, dt):
        s = self.spec
        if not s.reference_model:
            self.ref[:, 0], self.ref[:, 1], self.ref[:, 2] = psi_r, 0.0, 0.0
            return
        w, k = s.omega_ref, 2.0 * s.zeta_ref + 1.0
        psi, r, a = self.ref.T
        jerk = w ** 3 * wrap_angle(psi_r - psi) - k * w * w * r - k * w * a
        a_new = a + dt * jerk
        r_new = np.clip(r + dt * a, -s.r_max, s.r_max)
        self.ref[:, 0] = psi + dt * r
        self.ref[:, 1], self.ref[:, 2] = r_new, np.where(np.abs(r_new) >= s.r_max, 0.0, a_new)

    def _damping(self, nu):
        """[(C(nu) + D(nu)) nu]_1 and [(C(nu) + D(nu)) nu]_3 - d r at the measured velocities: the
        surge and yaw loads the law cancels, all but the linear yaw damping its poles account for."""
        load = np.einsum("...ij,...j->...i", hd.coriolis(self.params, nu) + hd.damping(self.params, nu), nu)
        return load[:, 0], load[:, 2] - self.d_r * nu[:, 2]

    def compute(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        s, dt = self.spec, self.dt
        eta, nu = np.asarray(eta, float).reshape(self.n, 3), np.asarray(nu, float).reshape(self.n, 3)
        ref = np.asarray(ref, float).reshape(self.n, 3, 3)
        self._reference(ref[:, 0, 2], dt)
        speed = np.hypot(ref[:, 1, 0], ref[:, 1, 1]) if s.speed is None else np.full(self.n, s.speed)
        u_rate = (speed - self.u_d) / s.surge_filter
        self.u_d += dt * u_rate
        psi_d, r_d, a_d = self.ref.T
        e_psi, e_r, e_u = wrap_angle(eta[:, 2] - psi_d), nu[:, 2] - r_d, nu[:, 0] - self.u_d
        damp_u, damp_r_nl = self._damping(nu)
        lam = s.surge_bandwidth
        tau = np.zeros((self.n, 3))
        tau[:, 0] = self.m_u * (u_rate - 2 * lam * e_u - lam * lam * self.int_u) + damp_u
        tau[:, 2] = (self.m_psi * a_d + self.d_r * r_d + damp_r_nl - self.kp * e_psi - self.kd * e_r
                     - self.ki * self.int_psi)
        if s.feedforward:
            cs = (np.cos(eta[:, 2]), np.sin(eta[:, 2]))
            ff = self.input_map.force(cs, np.asarray(delta_hat, float).reshape(self.n, 3))
            tau[:, 0] -= ff[:, 0]
            tau[:, 2] -= ff[:, 2]
        achieved = self.allocator.allocate(tau) @ self.allocator.B.T
        saturated = np.abs(achieved - tau)[:, [0, 2]] > _SATURATED
        self.int_u += np.where(saturated[:, 0], 0.0, dt * e_u)
        self.int_psi += np.where(saturated[:, 1], 0.0, dt * e_psi)
        for key, value in (("psi_d", psi_d), ("r_d", r_d), ("u_d", self.u_d), ("saturated", saturated)):
            self.internals[key][:] = value
        self._tau[:] = achieved
        return self._tau
