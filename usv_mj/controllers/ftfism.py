"""FTFISM-TTC: the fixed-time fast integral sliding-mode tracking law (Li et al. 2023, eqs. 28-30).

Sliding surface (eq. 28), per axis, with the integral as controller state I:

    S = x_e2 + k_s I,    I' = mu(x_e1) + mu(x_e2)
    mu(x_e1) = a1 sig^theta1(x_e1) + a2 x_e1 + a3 sig^theta2(x_e1)
    mu(x_e2) = b1 sig^theta3(x_e2) + b2 x_e2 + b3 sig^theta4(x_e2)

Control (eq. 30, signs and inverse reconstructed, docs/paper.md):

    tau = M R^T ( eta_d'' - Delta_hat - k_s (mu(x_e1) + mu(x_e2))
                  - l0 S - l1 sig^(2 - m/n)(S) - l2 sig^(m/n)(S) )

which gives S' = -l0 S - l1 sig^(2-m/n)(S) - l2 sig^(m/n)(S) + (Delta - Delta_hat) (eq. 33).
"""
from __future__ import annotations

from typing import Literal

import numba
import numpy as np

from usv_mj.controllers.common import Controller, TrackingSpec, check_controller_shapes, saturate, tracking_errors
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import SpecError, field, spec

__all__ = ["FTFISMSpec", "FTFISMGains", "FTFISM"]


@CONTROLLERS.register("ftfism", build=lambda s, *, dt, params, n: FTFISM(s, dt=dt, params=params, n=n))
@spec
class FTFISMSpec(TrackingSpec):
    """The FTFISM-TTC law (eqs. 28-30); the defaults are Table 2 of Li et al. (2023).

    ``integral_init``: ``"zero"`` (I(0) = 0, the paper: S(0) = x_e2(0)) or ``"sliding"``
    (I(0) = -x_e2(0)/k_s so S(0) = 0, the classical ISM choice, no reaching phase).
    ``anti_windup``: ``"none"`` (the paper) or ``"conditional"``: with ``tau_max`` set, a
    vessel whose commanded tau saturates on any axis keeps its integral for that period
    (conditional integration, Astrom & Hagglund 2006 sec. 3.5); without it, saturated
    actuators wind the integral up and S grows without bound.
    """

    k_s: float = field(1.0, unit="-", gt=0, doc="weight of the integral in S = x_e2 + k_s I (eq. 28)")
    a1: float = field(4.0, unit="m^(1-theta1)/s^2", gt=0, doc="gain of sig^theta1(x_e1) in mu(x_e1)")
    a2: float = field(4.0, unit="1/s^2", gt=0, doc="gain of x_e1 in mu(x_e1)")
    a3: float = field(4.0, unit="m^(1-theta2)/s^2", gt=0, doc="gain of sig^theta2(x_e1) in mu(x_e1)")
    b1: float = field(4.0, unit="(m/s)^(1-theta3)/s", gt=0, doc="gain of sig^theta3(x_e2) in mu(x_e2)")
    b2: float = field(4.0, unit="1/s", gt=0, doc="gain of x_e2 in mu(x_e2)")
    b3: float = field(4.0, unit="(m/s)^(1-theta4)/s", gt=0, doc="gain of sig^theta4(x_e2) in mu(x_e2)")
    theta1: float = field(0.3, unit="-", gt=0, lt=1, doc="low exponent on the position error")
    theta2: float = field(1.3, unit="-", gt=1, lt=2, doc="high exponent on the position error")
    theta3: float = field(0.3, unit="-", gt=0, lt=1, doc="low exponent on the velocity error")
    theta4: float = field(1.3, unit="-", gt=1, lt=2, doc="high exponent on the velocity error")
    l0: float = field(0.1, unit="1/s", ge=0, doc="linear reaching gain (eq. 30)")
    l1: float = field(0.7, unit="(m/s)^(m/n-1)/s", gt=0, doc="gain of sig^(2-m/n)(S), the fast reaching term")
    l2: float = field(0.5, unit="(m/s)^(1-m/n)/s", gt=0, doc="gain of sig^(m/n)(S), the near-surface term")
    m: int = field(5, unit="-", gt=0, odd=True, doc="numerator of the reaching exponent m/n (odd, m < n)")
    n: int = field(7, unit="-", gt=0, odd=True, doc="denominator of the reaching exponent m/n (odd)")
    integral_init: Literal["zero", "sliding"] = field("zero", doc="I(0): zero (the paper) or on the surface")
    anti_windup: Literal["none", "conditional"] = field("none", doc="hold the integral while tau saturates")

    def check(self):
        if not self.m < self.n:
            raise SpecError("m", self.m, f"expected an odd integer < n = {self.n}")

    @classmethod
    def paper(cls) -> "FTFISMSpec":
        """Table 2 of Li et al. (2023): k_s = 1, a_i = b_i = 4, theta = 0.3/1.3/0.3/1.3,
        l0 = 0.1, l1 = 0.7, l2 = 0.5, m = 5, n = 7 (the default)."""
        return cls()


FTFISMGains = FTFISMSpec  # the former name (compare.py, analysis.py and tests import it)


def mu(e, c1, c2, c3, p_low, p_high):
    """c1 sig^p_low(e) + c2 e + c3 sig^p_high(e) (eq. 28)."""
    a = np.abs(e)
    return np.sign(e) * (c1 * a ** p_low + c2 * a + c3 * a ** p_high)


class FTFISM(Controller):
    """The FTFISM-TTC law for a fleet; state: the surface integral I ``(n, 3)``.

    ``internals``: ``s`` (S), ``integral`` (I). ``compute`` uses I at t and then advances it
    by forward Euler over the control period (zero-order hold).
    """

    name = "ftfism"

    def __init__(self, spec: FTFISMSpec = FTFISMSpec(), *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n, tau_max=spec.tau_max)
        self.gains = g = spec
        self.wrap_heading = spec.wrap_heading
        self.integral = np.zeros((n, 3))
        self.s = np.zeros((n, 3))
        self.internals = {"s": self.s, "integral": self.integral}
        self._integral_prev = np.zeros((n, 3))
        hold = g.tau_max is not None and g.anti_windup == "conditional"
        self._state = (self._packed(float(g.wrap_heading), float(hold), g.k_s, g.a1, g.a2, g.a3, g.b1, g.b2, g.b3,
                                    g.theta1, g.theta2, g.theta3, g.theta4, g.l0, g.l1, g.l2, g.m / g.n),
                       self.input_map.mass, self.integral, self.s, self._integral_prev)

    def reset(self, t, eta, nu, ref):
        self.integral[:] = 0.0
        if self.gains.integral_init == "sliding":
            _, e2, _ = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
            self.integral[:] = -e2 / self.gains.k_s
        self.s[:] = 0.0

    def compute(self, t, eta, nu, ref, delta_hat):
        return self._run(ftfism_step, eta, nu, ref, delta_hat)

    def kernel_spec(self):
        """``(ftfism_step, (packed gains, M (n, 3, 3), I, S, I before the step (n, 3)))``; see
        :class:`Controller`."""
        return ftfism_step, self._state

    def _hold_saturated(self, tau):
        saturated = np.any(np.abs(tau) > self.tau_max, axis=1)
        self.integral[saturated] = self._integral_prev[saturated]

    def compute_numpy(self, t, eta, nu, ref, delta_hat):
        """The same law in plain numpy (the readable reference the compiled kernel must match)."""
        g = self.gains
        e1, e2, cs = tracking_errors(eta, nu, ref, wrap_heading=self.wrap_heading)
        mu_sum = mu(e1, g.a1, g.a2, g.a3, g.theta1, g.theta2) + mu(e2, g.b1, g.b2, g.b3, g.theta3, g.theta4)
        self.s[:] = e2 + g.k_s * self.integral
        r = g.m / g.n
        abs_s = np.abs(self.s)
        reach = np.sign(self.s) * (g.l0 * abs_s + g.l1 * abs_s ** (2.0 - r) + g.l2 * abs_s ** r)
        accel = ref[:, 2] - delta_hat - g.k_s * mu_sum - reach
        self._integral_prev[:] = self.integral
        self.integral += self.dt * mu_sum
        tau = self.input_map.force(cs, accel)
        if self.tau_max is not None and g.anti_windup == "conditional":
            self._hold_saturated(tau)
        return saturate(tau, self.tau_max)


@numba.njit(cache=True)
def _pow_terms(e, c1, c2, c3, p_low, p_high):
    a = abs(e)
    if a == 0.0:
        return 0.0
    v = c1 * a ** p_low + c2 * a + c3 * a ** p_high
    return v if e > 0 else -v


@numba.njit(cache=True, inline="always")
def _ftfism_kernel(eta, nu, ref, delta_hat, integral, s_out, mass, g, dt, wrap, tau):
    """Compiled :meth:`FTFISM.compute_numpy`: per vessel and axis, no allocation."""
    k_s, r = g[0], g[14]
    for i in range(eta.shape[0]):
        c, sn = np.cos(eta[i, 2]), np.sin(eta[i, 2])
        x2_0 = c * nu[i, 0] - sn * nu[i, 1]
        x2_1 = sn * nu[i, 0] + c * nu[i, 1]
        a0 = a1 = a2 = 0.0
        for j in range(3):
            e1 = eta[i, j] - ref[i, 0, j]
            if wrap and j == 2:
                e1 = (e1 + np.pi) % (2.0 * np.pi) - np.pi
            x2 = x2_0 if j == 0 else (x2_1 if j == 1 else nu[i, 2])
            e2 = x2 - ref[i, 1, j]
            mu_sum = _pow_terms(e1, g[1], g[2], g[3], g[7], g[8]) + _pow_terms(e2, g[4], g[5], g[6], g[9], g[10])
            s = e2 + k_s * integral[i, j]
            s_out[i, j] = s
            reach = _pow_terms(s, g[12], g[11], g[13], 2.0 - r, r)
            acc = ref[i, 2, j] - delta_hat[i, j] - k_s * mu_sum - reach
            integral[i, j] += dt * mu_sum
            if j == 0:
                a0 = acc
            elif j == 1:
                a1 = acc
            else:
                a2 = acc
        b0 = c * a0 + sn * a1       # R^T a
        b1 = -sn * a0 + c * a1
        for j in range(3):
            tau[i, j] = mass[i, j, 0] * b0 + mass[i, j, 1] * b1 + mass[i, j, 2] * a2


@numba.njit(cache=True)
def ftfism_step(eta, nu, ref, delta_hat, dt, tau_out, p, mass, integral, s_out, integral_prev):
    """One :meth:`FTFISM.compute` (kernel, conditional anti-windup, saturation); ``p`` =
    [tau_max x3, wrap, hold, the 15 gains of :func:`_ftfism_kernel`]."""
    check_controller_shapes(eta, nu, ref, delta_hat, tau_out)
    hold = p[4] != 0.0
    if hold:
        integral_prev[:] = integral
    _ftfism_kernel(eta, nu, ref, delta_hat, integral, s_out, mass, p[5:], dt, p[3] != 0.0, tau_out)
    for i in range(tau_out.shape[0]):
        saturated = False
        for j in range(3):
            v, m = tau_out[i, j], p[j]
            saturated |= abs(v) > m
            tau_out[i, j] = m if v > m else (-m if v < -m else v)
        if hold and saturated:
            integral[i, :] = integral_prev[i, :]
