"""Heading autopilot and surge-speed controller for underactuated hulls (Fossen 2021, ch. 15.3).

Yaw, with m = 1 / (M^-1)_33 [kg m^2] (the yaw inertia seen through the sway coupling) and the
linear yaw damping d = -N_r [kg m^2/s], is m r' + d r = N. PID pole placement at natural
frequency w_n and damping ratio zeta (Fossen 2021, Algorithm 15.1):

    K_p = m w_n^2,   K_d = 2 zeta w_n m - d,   K_i = (w_n / 10) K_p

    N = m a_d + d r_d - K_p psi~ - K_d r~ - K_i int(psi~) + N_nl - [tau_d]_3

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

by forward Euler at the control period, as Fossen's ``refModel3`` (PythonVehicleSimulator) except at
the rate limit: there a_d is set to 0 (Fossen's keeps integrating a_d while r_d is clipped, which winds
it up and overshoots when r_d leaves the limit). Linear and unsaturated it is the filter
psi_d / psi_r = w_r^3 / ((s + w_r)(s^2 + 2 zeta_r w_r s + w_r^2)) (``tests/test_autopilot.py``).

Surge, m_u = M_11: X = m_u (u_d' - 2 l ~u - l^2 int(~u)) + [(C(nu) + D(nu)) nu]_1 -
[tau_d]_1, u_d low-pass filtered (time constant T_u) from the reference speed
|eta_d'[0:2]|. [X, 0, N] is allocated on the vessel's thrusters (:class:`ThrustAllocator`,
box-constrained least squares); the law returns what the thrusters can give, tau = B f, and
stops each integral while its axis saturates (conditional integration, anti-windup).

With ``cancel_loads = false`` N_nl = 0 and the surge's load is the linear drag at the desired speed,
-X_u u_d (Fossen's autopilot: the Nomoto model only), for hulls in a current: the loads act on the
velocity relative to the water, and cancelling them at the ground velocity (a sway of the current's
sign opposite to the relative one) turns the Munk moment's cancellation into a push the wrong way.

Observer feed-forward (``feedforward = true``, with an ``observer``): the observers estimate the
paper's lumped term Delta = eta'' - R M^-1 tau = d + R M^-1 (-(C + D) nu) + R S(r) nu
(:func:`usv_mj.observers.common.lumped_disturbance`), which holds the hydrodynamic loads this law
already cancels; the external body force is what is left, tau_d = M (R^T Delta_hat - S(r) nu) +
(C(nu) + D(nu)) nu, and only that is subtracted (subtracting M R^T Delta_hat would cancel the
damping twice: a yaw limit cycle of +-0.3 rad on a 0.6 rad heading step with the FT-DO).
"""
from __future__ import annotations

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj import vessels
from usv_mj.actuation import ThrustAllocator, ThrusterLayout
from usv_mj.controllers.autopilot_kernel import HULL_KEYS, autopilot_numpy, autopilot_step
from usv_mj.controllers.common import Controller
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import SpecError, field, spec

__all__ = ["AutopilotSpec", "HeadingAutopilot", "autopilot_gains", "design_step", "design_overshoot", "planar_design"]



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
    cancel_loads: bool = field(True, doc="cancel (C + D) nu at the measured velocities; false: the linear Nomoto and "
                               "surge design model only (d r_d, -X_u u_d): in a current the loads act on the "
                               "relative velocity, which the law does not know")
    feedforward: bool = field(False, doc="subtract the external force the observer's Delta_hat gives (needs an observer)")
    vessel: str = field("cybership2", unit="-", doc="registered vessel whose thrusters allocate [X, 0, N]")
    layout: str | None = field("underactuated", unit="-", doc="its thruster layout (vessel.toml); none: its first; "
                               "'propellers' on a 6-DOF vessel (its two propellers)")

    vessel_dynamics = ("planar_3dof", "otter_6dof")  # planar hulls, or the Otter through its planar design model

    def check_vessel(self, where: str, definition, actuators, observer) -> None:
        """Refuse (:class:`SpecError` under ``where``) an allocation on thrusters the vessel does not
        drive: ``vessel`` must be its name, ``layout`` one of its layouts and, with ``thrusters``
        actuators, the same layout (none: the vessel's first); ``feedforward`` needs an observer."""
        model = definition.name
        if self.vessel != model:
            raise SpecError(f"{where}.vessel", self.vessel, f"expected the vessel's model {model!r} (the autopilot "
                            "allocates onto that vessel's thrusters)")
        if definition.dynamics != "planar_3dof":
            if self.layout != "propellers" or actuators.kind != "propellers":
                raise SpecError(f"{where}.layout", self.layout, f"expected 'propellers' with actuators 'propellers' "
                                f"on a {definition.dynamics} vessel")
            return
        layout = self.layout or (definition.default_layout if definition.thrusters else None)
        if layout not in definition.thrusters:
            raise SpecError(f"{where}.layout", self.layout, f"expected a thruster layout of {model}: "
                            f"{', '.join(definition.thrusters)}")
        driven = getattr(actuators, "layout", False)
        if driven is not False and (driven or definition.default_layout) != layout:
            raise SpecError(f"{where}.layout", self.layout, f"expected the actuators' layout "
                            f"{driven or definition.default_layout!r} (vessels' actuators.layout)")
        if self.feedforward and observer.kind == "none":
            raise SpecError(f"{where}.feedforward", True, "expected false without an observer (observer.kind = 'none')")


def planar_design(definition):
    """(HullParams, ThrusterLayout) of a 6-DOF Otter-type vessel's surge-sway-yaw, in the planar frame
    (world z up, body FLU): M and D restricted to [u, v, r] (Fossen's FRD flips v and r; m_23 keeps
    its sign), D_66's quadratic term k_rr D_66 |r| r as N_|r|r, no roll/pitch coupling; the two
    propellers as fixed thrusters at y = -+l (FLU: port +), thrust bounds those of the shaft limits
    (k_reverse scaled so that k_reverse n_max^2 = k_neg n_min^2)."""
    otter = definition.hull
    p, m_rb, m_a, d = otter.params, otter.M_RB, otter.M_A, np.diag(otter.D)
    m = otter.m_total
    hull = hd.HullParams(
        m=m, I_z=float(m_rb[5, 5]), x_g=float(m_rb[1, 5] / m), X_udot=-float(m_a[0, 0]), Y_vdot=-float(m_a[1, 1]),
        Y_rdot=-float(m_a[1, 5]), N_vdot=-float(m_a[5, 1]), N_rdot=-float(m_a[5, 5]), X_u=-float(d[0]), X_uu=0.0,
        X_uuu=0.0, Y_v=-float(d[1]), Y_vv=0.0, Y_rv=0.0, Y_r=0.0, Y_vr=0.0, Y_rr=0.0, N_v=0.0, N_vv=0.0, N_rv=0.0,
        N_r=-float(d[5]), N_vr=0.0, N_rr=-p.N_rr_factor * float(d[5]),
        source=f"planar design model of {definition.name} (usv_mj.controllers.autopilot.planar_design)")
    arm, ratio = abs(otter.l1), (otter.n_min / otter.n_max) ** 2
    layout = ThrusterLayout(names=("port", "stbd"), positions=np.array([[0.0, arm], [0.0, -arm]]),
                            directions=np.array([[1.0, 0.0], [1.0, 0.0]]), k_forward=np.full(2, p.k_pos),
                            k_reverse=np.full(2, p.k_neg * ratio), n_max=np.full(2, otter.n_max),
                            time_constant=np.full(2, p.T_n), rate_limit=np.full(2, 1e9),
                            source=f"{definition.name}'s two propellers (planar_design)")
    return hull, layout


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
    ``internals``: ``psi_d``, ``r_d``, ``u_d``, ``saturated`` (1 where an axis saturated).
    ``compute`` runs the compiled :func:`~usv_mj.controllers.autopilot_kernel.autopilot_step`
    (``kernel_spec``); ``compute_numpy`` its numpy twin on the same state, bit for bit."""

    name = "autopilot"

    def __init__(self, spec: AutopilotSpec = AutopilotSpec(), *, dt, params, n):
        s = spec
        definition = vessels.get(s.vessel)
        if params is None:            # a 6-DOF vessel (compose passes no planar hull): its planar design model
            hull, layout = planar_design(definition)
            params = hd.FleetParams((hull,) * n)
        else:
            layout = definition.layout(s.layout)
        self.allocator = al = ThrustAllocator(layout)
        super().__init__(dt=dt, params=params, n=n)
        self.spec = spec
        mass = np.ascontiguousarray(np.broadcast_to(hd.mass_matrix(params), (n, 3, 3)), dtype=float)
        self.m_psi = 1.0 / np.linalg.inv(mass)[:, 2, 2]
        self.m_u = mass[:, 0, 0].copy()
        d_r = -np.broadcast_to(np.asarray(params.N_r, dtype=float), (n,))
        self.kp, self.kd, self.ki = autopilot_gains(self.m_psi, d_r, s.omega_n, s.zeta, s.integral)
        self.d_r = d_r
        lay = al.layout
        packed = [s.reference_model, s.omega_ref ** 3, 2.0 * s.zeta_ref + 1.0, s.omega_ref, s.r_max,
                  s.speed is not None, 0.0 if s.speed is None else s.speed, s.surge_filter, s.surge_bandwidth,
                  s.feedforward, *al.weights, s.cancel_loads]
        hull = np.stack([np.broadcast_to(np.asarray(getattr(params, k), dtype=float), (n,)) for k in HULL_KEYS], -1)
        d_u = -np.broadcast_to(np.asarray(params.X_u, dtype=float), (n,))
        coef = np.stack([self.m_psi, self.m_u, d_r, *np.broadcast_arrays(self.kp, self.kd, self.ki), d_u], -1)
        bounds = np.stack([lay.f_min, lay.f_max, lay.f_min - al._tol, lay.f_max + al._tol])
        self.state = np.zeros((n, 6))          # psi_d, r_d, a_d, u_d, int psi, int u
        self._internals = np.zeros((n, 5))     # psi_d, r_d, u_d, saturated X, saturated N
        self._state = tuple(np.ascontiguousarray(a, dtype=float) for a in (
            np.array(packed, dtype=float), hull, coef, mass)) + (self.state, self._internals) + tuple(
            np.ascontiguousarray(a, dtype=float) for a in (al._gain, al._offset, al._A, al.B, bounds,
                                                           np.zeros(lay.k)))
        self.internals = {"psi_d": self._internals[:, 0], "r_d": self._internals[:, 1],
                          "u_d": self._internals[:, 2], "saturated": self._internals[:, 3:5]}

    def reset(self, t, eta, nu, ref) -> None:
        eta, nu = np.asarray(eta, float).reshape(self.n, 3), np.asarray(nu, float).reshape(self.n, 3)
        self.state[:] = 0.0
        self.state[:, 0] = eta[:, 2] if self.spec.reference_model else np.asarray(ref, float).reshape(self.n, 3, 3)[:, 0, 2]
        self.state[:, 3] = nu[:, 0]

    def kernel_spec(self):
        """``(autopilot_step, (packed spec, hull (n, 21), gains (n, 6), M (n, 3, 3), state (n, 6),
        internals (n, 5), the allocator's gains, offsets, W B, B, bounds, scratch))``; see
        :class:`Controller`."""
        return autopilot_step, self._state

    def compute(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        return self._run(autopilot_step, eta, nu, ref, delta_hat)

    def compute_numpy(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        """The same law in numpy (:func:`~usv_mj.controllers.autopilot_kernel.autopilot_numpy`)."""
        eta, nu, delta_hat = (np.asarray(a, float).reshape(self.n, 3) for a in (eta, nu, delta_hat))
        autopilot_numpy(eta, nu, np.asarray(ref, float).reshape(self.n, 3, 3), delta_hat, self.dt, self._tau,
                        *self._state)
        return self._tau
