"""Ocean current: constant, slowly varying (first-order Gauss-Markov) and linear in space.

The current is one field shared by the fleet (a basin, not one current per vessel):

    V_c(t, p) = V(t) [cos beta(t), sin beta(t)] + G (p - p_0)          [m/s], world frame

    V(t)    = V_bar + dV(t),     dV'    = -dV / T_c    + w_V,  var(dV)    -> sigma_V^2
    beta(t) = beta_bar + db(t),  db'    = -db / T_c    + w_b,  var(db)    -> sigma_b^2

(Fossen 2021, Sec. 10.3: first-order Gauss-Markov with a saturating limit
V_min <= V <= V_max). ``beta`` is the direction the water flows *towards*, measured in the world
frame from x towards y -- the same "going to" convention as wind and waves in this package. ``step``
uses the exact discretization of the Ornstein-Uhlenbeck process,

    dV_{k+1} = exp(-h/T_c) dV_k + sigma_V sqrt(1 - exp(-2h/T_c)) xi_k,   xi_k ~ N(0, 1),

so the statistics do not depend on the step size h. ``G`` [1/s] is a constant 2x2 gradient; the
relative-velocity formulation nu_r = nu - R^T [V_c, 0] used by the simulator assumes an irrotational
current, i.e. a symmetric ``G`` (a shear G = [[0, a], [0, 0]] is accepted but is then only
approximate). The hull is driven through nu_r by the simulator, not by a force from this module.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usv_mj.registry import DISTURBANCES
from usv_mj.specs import SpecError, field as spec_field, spec

__all__ = ["CurrentParams", "Current", "CurrentSpec"]


@dataclass(frozen=True, kw_only=True)
class CurrentParams:
    """A current field (Fossen 2021, Sec. 10.3).

    Fields: ``speed`` V_bar [m/s] (mean, >= 0); ``direction`` beta_bar [rad], towards which the
    water flows (world, from x towards y); ``time_constant`` T_c [s] of the Gauss-Markov process
    (``inf`` = constant current); ``speed_sigma`` sigma_V [m/s] and ``direction_sigma`` sigma_b
    [rad], stationary standard deviations; ``speed_limits`` (V_min, V_max) [m/s], the saturation of
    Fossen's Sec. 10.3 limiter; ``gradient`` G [1/s], shape (2, 2), dV_c/dp; ``origin`` p_0 [m], shape (2,).
    """

    speed: float = 0.0
    direction: float = 0.0
    time_constant: float = math.inf
    speed_sigma: float = 0.0
    direction_sigma: float = 0.0
    speed_limits: tuple[float, float] = (0.0, math.inf)
    gradient: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self):
        object.__setattr__(self, "gradient", np.asarray(self.gradient, dtype=float).reshape(2, 2))
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=float).reshape(2))
        lo, hi = (float(v) for v in self.speed_limits)
        object.__setattr__(self, "speed_limits", (lo, hi))
        for name in ("speed", "speed_sigma", "direction_sigma"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"current {name} = {value!r}: expected a finite number >= 0")
        if not np.isfinite(self.direction):
            raise ValueError(f"current direction = {self.direction!r}: expected a finite angle [rad]")
        if not self.time_constant > 0:
            raise ValueError(f"current time_constant = {self.time_constant!r}: expected > 0 s (inf = constant)")
        if not (0 <= lo <= self.speed <= hi):
            raise ValueError(f"current speed_limits = {self.speed_limits!r}: expected 0 <= V_min <= speed "
                             f"({self.speed}) <= V_max")
        if not np.all(np.isfinite(self.gradient)) or not np.all(np.isfinite(self.origin)):
            raise ValueError("current gradient and origin: expected finite numbers")

    @property
    def varying(self) -> bool:
        return math.isfinite(self.time_constant) and (self.speed_sigma > 0 or self.direction_sigma > 0)


class Current:
    """The current field; ``velocity(t, xy)`` is read-only, ``step(dt)`` advances V(t), beta(t)."""

    effect = "current"  # how it acts (usv_mj.environment.Environment): the relative velocity

    def __init__(self, params: CurrentParams, rng: np.random.Generator | None = None):
        self.params = params
        self._dv = 0.0
        self._db = 0.0
        self.reset(rng if rng is not None else np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the Gauss-Markov state from its stationary distribution; keep ``rng`` for ``step``."""
        self._rng = rng
        p = self.params
        if p.varying:
            self._dv, self._db = rng.standard_normal(2) * (p.speed_sigma, p.direction_sigma)
        else:
            self._dv, self._db = 0.0, 0.0

    @property
    def speed(self) -> float:
        """V(t) [m/s], saturated to ``speed_limits``."""
        lo, hi = self.params.speed_limits
        return min(max(self.params.speed + self._dv, lo), hi)

    @property
    def direction(self) -> float:
        """beta(t) [rad], the direction the water flows towards."""
        return self.params.direction + self._db

    def step(self, dt: float) -> None:
        """Advance the Gauss-Markov state by ``dt`` [s] (exact discretization; no-op if constant)."""
        p = self.params
        if not p.varying or dt <= 0:
            return
        phi = math.exp(-dt / p.time_constant)
        gain = math.sqrt(max(0.0, 1.0 - phi * phi))
        xi = self._rng.standard_normal(2)
        self._dv = phi * self._dv + p.speed_sigma * gain * xi[0]
        self._db = phi * self._db + p.direction_sigma * gain * xi[1]
        # Fossen's limiter: keep the state where the saturated speed is (no wind-up beyond a limit).
        lo, hi = p.speed_limits
        self._dv = min(max(self._dv, lo - p.speed), hi - p.speed)

    def velocity(self, t, xy) -> np.ndarray:
        """V_c at positions ``xy`` [m], shape ``(..., 2)`` -> ``(..., 2)`` [m/s], world frame.

        ``t`` [s] is accepted for the common disturbance signature; the time variation lives in the
        Gauss-Markov state advanced by :meth:`step`.
        """
        xy = np.asarray(xy, dtype=float)
        beta = self.direction
        uniform = self.speed * np.array([math.cos(beta), math.sin(beta)])
        return uniform + (xy - self.params.origin) @ self.params.gradient.T

    def body_velocity(self, t, eta) -> np.ndarray:
        """nu_c = R(psi)^T [V_c, 0] [m/s, m/s, rad/s] in the body frame, shape ``(n, 3)``."""
        eta = np.asarray(eta, dtype=float)
        vc = self.velocity(t, eta[..., :2])
        c, s = np.cos(eta[..., 2]), np.sin(eta[..., 2])
        out = np.zeros(eta.shape)
        out[..., 0] = c * vc[..., 0] + s * vc[..., 1]
        out[..., 1] = -s * vc[..., 0] + c * vc[..., 1]
        return out


# -- the "current" kind ---------------------------------------------------------------------------
def _build(s: "CurrentSpec", *, n, rng, hulls) -> Current:
    params = CurrentParams(
        speed=s.speed, direction=math.radians(s.direction_deg), time_constant=s.time_constant,
        speed_sigma=s.speed_sigma, direction_sigma=math.radians(s.direction_sigma_deg),
        speed_limits=(s.speed_min, s.speed_max), gradient=np.asarray(s.gradient, dtype=float),
        origin=np.asarray(s.origin, dtype=float))
    return Current(params, rng)


@DISTURBANCES.register("current", build=_build)
@spec
class CurrentSpec:
    """An ocean current shared by the vessels (Fossen 2021, Sec. 10.3); enters through nu_r."""

    effect = "current"
    speed: float = spec_field(0.0, unit="m/s", ge=0, doc="mean speed V_bar")
    direction_deg: float = spec_field(0.0, unit="deg", doc="direction the water flows to (world, from x towards y)")
    time_constant: float = spec_field(math.inf, unit="s", gt=0, allow_inf=True,
                                      doc="T_c of the Gauss-Markov variation (inf: constant)")
    speed_sigma: float = spec_field(0.0, unit="m/s", ge=0, doc="stationary std of the speed variation")
    direction_sigma_deg: float = spec_field(0.0, unit="deg", ge=0, doc="stationary std of the direction variation")
    speed_min: float = spec_field(0.0, unit="m/s", ge=0, doc="V_min of the speed limiter (<= speed)")
    speed_max: float = spec_field(math.inf, unit="m/s", ge=0, allow_inf=True,
                                  doc="V_max of the speed limiter (>= speed)")
    gradient: tuple[tuple[float, float], tuple[float, float]] = spec_field(
        ((0.0, 0.0), (0.0, 0.0)), unit="1/s", doc="[[dVx/dx, dVx/dy], [dVy/dx, dVy/dy]], symmetric for nu_r to be exact")
    origin: tuple[float, float] = spec_field((0.0, 0.0), unit="m", doc="p_0, where the gradient adds nothing")

    def check(self) -> None:
        if not self.speed_min <= self.speed:
            raise SpecError("speed_min", self.speed_min, f"expected a number <= speed = {self.speed:g}")
        if not self.speed_max >= self.speed:
            raise SpecError("speed_max", self.speed_max, f"expected a number >= speed = {self.speed:g}")
