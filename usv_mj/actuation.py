"""Actuation: thruster layout, thrust allocation under saturation, propeller dynamics.

    tau = B f,  B = configuration_matrix(layout) in R^{3 x k},  column i = [d_x, d_y, x d_y - y d_x]

(Fossen 2021, Ch. 11, control allocation with fixed thrusters; body frame, z up, y to port, so a thruster
at (x, y) pushing along (d_x, d_y) yields the yaw moment x d_y - y d_x.)

Thrust from shaft speed n [rev/s] (Skjetne, Smogeli & Fossen 2004, thruster model without the advance-speed
term): T = T+ |n| n for n >= 0 and T = T- |n| n for n < 0, |n| <= n_max.

Allocation solves, for every vessel at once, the box-constrained least-squares problem

    f* = argmin ||W (B f - tau)||^2   s.t.  f_min <= f <= f_max

exactly, by enumerating the 3^k active sets (each thruster free, at its lower or at its upper
bound; 27 for k = 3) with the free-variable least-squares gains precomputed: the minimum-cost
feasible candidate is the optimum because the problem is strictly convex (B has full column rank;
a ridge 1e-9 ||WB||^2 |f|^2 is added otherwise). When tau is feasible the all-free candidate is
f = B^+ tau with zero residual and is returned without the enumeration (fast path). Cost: one
(n, 3) x (3, k) product when feasible, a few (n, 27, 3) array operations for the saturated rows; no
Python loop over vessels and no scipy call (scipy's ``lsq_linear`` takes ~180 us per vessel here).

Propeller dynamics: first-order shaft-speed lag n' = (n_c - n) / T_n, discretized exactly,
n_c = n(f_cmd) from the inverse thrust law, then the change limited to |n'| <= rate_limit and
|n| <= n_max. Every number of a vessel's layouts (positions, thrust coefficients, T_n, limits) is
in its folder's ``vessel.toml`` (:mod:`usv_mj.vessels`).
"""
from __future__ import annotations

import itertools
from typing import Literal
from dataclasses import dataclass, field as dataclass_field

import numpy as np

from usv_mj.registry import ACTUATORS
from usv_mj.specs import field, spec

__all__ = ["ThrusterLayout", "configuration_matrix", "ThrustAllocator", "PropellerDynamics",
           "GeneralizedActuation", "ThrusterActuation", "GeneralizedSpec", "ThrustersSpec", "PropellerAllocation",
           "PropellersSpec"]


def _vector(value, k, name):
    arr = np.broadcast_to(np.asarray(value, dtype=float), (k,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"thruster {name} = {np.asarray(value).tolist()!r}: expected finite numbers > 0")
    return arr


@dataclass(frozen=True, kw_only=True)
class ThrusterLayout:
    """k fixed thrusters (body frame).

    ``names`` (k,) suffixes for MJCF sites ``<vessel>_thruster_<name>``; ``positions`` (k, 2) [m];
    ``directions`` (k, 2) unit thrust directions (the site's x axis); ``k_forward`` T+ and
    ``k_reverse`` T- (k,) [N/(rev/s)^2]; ``n_max`` (k,) [rev/s]; ``time_constant`` (k,) [s];
    ``rate_limit`` (k,) [rev/s^2]. ``f_max = T+ n_max^2``, ``f_min = -T- n_max^2`` [N].
    """

    names: tuple[str, ...]
    positions: np.ndarray
    directions: np.ndarray
    k_forward: np.ndarray
    k_reverse: np.ndarray
    n_max: np.ndarray
    time_constant: np.ndarray
    rate_limit: np.ndarray
    source: str = ""
    f_min: np.ndarray = dataclass_field(init=False, repr=False)
    f_max: np.ndarray = dataclass_field(init=False, repr=False)

    def __post_init__(self):
        k = len(self.names)
        pos = np.asarray(self.positions, dtype=float)
        dirs = np.asarray(self.directions, dtype=float)
        if pos.shape != (k, 2) or dirs.shape != (k, 2):
            raise ValueError(f"thruster positions {pos.shape} and directions {dirs.shape}: expected ({k}, 2)")
        norm = np.linalg.norm(dirs, axis=1)
        if not np.allclose(norm, 1.0, atol=1e-9):
            raise ValueError(f"thruster directions have norms {norm.tolist()}: expected unit vectors")
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "directions", dirs)
        for name in ("k_forward", "k_reverse", "n_max", "time_constant", "rate_limit"):
            object.__setattr__(self, name, _vector(getattr(self, name), k, name))
        object.__setattr__(self, "f_max", self.k_forward * self.n_max ** 2)
        object.__setattr__(self, "f_min", -self.k_reverse * self.n_max ** 2)

    @property
    def k(self) -> int:
        return len(self.names)

    @property
    def yaw(self) -> np.ndarray:
        """Site yaw angles [rad] (k,), the rotation about body z that takes body x to ``directions``."""
        return np.arctan2(self.directions[:, 1], self.directions[:, 0])

    def thrust(self, n) -> np.ndarray:
        """T(n) [N] from shaft speed n [rev/s], shape ``(..., k)``."""
        n = np.asarray(n, dtype=float)
        return np.where(n >= 0, self.k_forward, self.k_reverse) * np.abs(n) * n

    def speed(self, f) -> np.ndarray:
        """n(T) [rev/s], the inverse of :meth:`thrust` (no saturation)."""
        f = np.asarray(f, dtype=float)
        return np.sign(f) * np.sqrt(np.abs(f) / np.where(f >= 0, self.k_forward, self.k_reverse))

    def replace(self, **overrides) -> "ThrusterLayout":
        values = {name: getattr(self, name) for name in ("names", "positions", "directions", "k_forward",
                                                          "k_reverse", "n_max", "time_constant",
                                                          "rate_limit", "source")}
        values.update(overrides)
        return ThrusterLayout(**values)


def configuration_matrix(layout: ThrusterLayout) -> np.ndarray:
    """B (3, k) with tau = B f: rows X = d_x f, Y = d_y f, N = (x d_y - y d_x) f."""
    p, d = layout.positions, layout.directions
    return np.stack([d[:, 0], d[:, 1], p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0]])


class ThrustAllocator:
    """Box-constrained weighted least-squares allocation, exact for k <= 8 (3^k active sets).

    ``weights`` (3,) are W's diagonal [1/N, 1/N, 1/(N m)]: the residual X, Y, N trade-off under
    saturation (default 1, 1, 1).
    """

    def __init__(self, layout: ThrusterLayout, weights=(1.0, 1.0, 1.0), B=None):
        k = layout.k
        if k > 8:
            raise ValueError(f"thruster layout has k = {k} thrusters: the active-set enumeration supports k <= 8")
        self.layout = layout
        self.weights = np.asarray(weights, dtype=float).reshape(3)
        if np.any(self.weights <= 0):
            raise ValueError(f"allocation weights = {self.weights.tolist()}: expected three numbers > 0")
        self.B = configuration_matrix(layout) if B is None else np.asarray(B, dtype=float)
        if self.B.shape != (3, k):
            raise ValueError(f"configuration matrix of shape {self.B.shape}: expected (3, {k}) for this layout")
        A = self.weights[:, None] * self.B
        ridge = 0.0 if np.linalg.matrix_rank(A) == k else 1e-9 * np.linalg.norm(A) ** 2
        bounds = np.stack([layout.f_min, layout.f_max])              # (2, k)
        gains, offsets = [], []
        for pattern in itertools.product((0, 1, 2), repeat=k):       # 0 free, 1 lower, 2 upper
            pattern = np.array(pattern)
            free = pattern == 0
            fixed = np.where(pattern == 1, bounds[0], np.where(pattern == 2, bounds[1], 0.0))
            gain = np.zeros((k, 3))
            if free.any():
                af = A[:, free]
                pinv = np.linalg.solve(af.T @ af + ridge * np.eye(free.sum()), af.T)
                gain[free] = pinv
                fixed = fixed.copy()
                fixed[free] = -pinv @ (A @ fixed)
            gains.append(gain)
            offsets.append(fixed)
        self._gain = np.array(gains)           # (P, k, 3): f = gain @ (W tau) + offset
        self._offset = np.array(offsets)       # (P, k)
        self._gain_flat = self._gain.reshape(-1, 3).T.copy()   # (3, P k)
        self._A = A
        self._tol = 1e-9 * np.maximum(1.0, np.abs(bounds).max())

    def allocate(self, tau) -> np.ndarray:
        """f (n, k) [N] for tau (n, 3) [N, N, N m]; exact when feasible, else the constrained optimum."""
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        wt = tau * self.weights
        lo, hi = self.layout.f_min - self._tol, self.layout.f_max + self._tol
        # Fast path: the unconstrained optimum (pattern 0, all free) is the answer wherever feasible.
        f = wt @ self._gain[0].T + self._offset[0]
        inside = np.all((f >= lo) & (f <= hi), axis=-1)
        if not inside.all():
            f[~inside] = self._enumerate(wt[~inside], lo, hi)
        return np.clip(f, self.layout.f_min, self.layout.f_max)

    def _enumerate(self, wt, lo, hi):
        n, (p, k) = wt.shape[0], self._offset.shape
        cand = (wt @ self._gain_flat).reshape(n, p, k) + self._offset                # (n, P, k)
        feasible = np.all((cand >= lo) & (cand <= hi), axis=-1)                      # (n, P)
        resid = cand @ self._A.T - wt[:, None, :]
        cost = np.where(feasible, np.sum(resid * resid, axis=-1), np.inf)
        return cand[np.arange(n), np.argmin(cost, axis=1)]


class PropellerDynamics:
    """Shaft-speed lag, rate limit and saturation for n vessels x k thrusters (module docstring)."""

    def __init__(self, layout: ThrusterLayout, n: int = 1):
        self.layout = layout
        self.reset(n)

    def reset(self, n: int | None = None) -> None:
        """Stop every propeller (n = 0 rev/s); ``n`` vessels if given."""
        n = self.shaft_speed.shape[0] if n is None else int(n)
        self.shaft_speed = np.zeros((n, self.layout.k))

    @property
    def thrust(self) -> np.ndarray:
        """The actual thrust T(n) [N], (n, k)."""
        return self.layout.thrust(self.shaft_speed)

    def step(self, f_cmd, dt: float) -> np.ndarray:
        """Advance by ``dt`` [s] towards the commanded thrust ``f_cmd`` (n, k) [N]; return T (n, k)."""
        lay = self.layout
        n_cmd = lay.speed(np.clip(f_cmd, lay.f_min, lay.f_max))
        target = n_cmd + (self.shaft_speed - n_cmd) * np.exp(-dt / lay.time_constant)
        step = np.clip(target - self.shaft_speed, -lay.rate_limit * dt, lay.rate_limit * dt)
        self.shaft_speed = np.clip(self.shaft_speed + step, -lay.n_max, lay.n_max)
        return self.thrust


class GeneralizedActuation:
    """Ideal actuation: tau_actual = tau_cmd, optionally clipped to ``limits`` (3,) [N, N, N m]."""

    kind = "generalized"

    def __init__(self, n: int = 1, limits=None):
        self.limits = None if limits is None else np.asarray(limits, dtype=float).reshape(3)
        self.reset(n)

    def reset(self, n: int | None = None) -> None:
        self.n = getattr(self, "n", 1) if n is None else int(n)
        self.tau = np.zeros((self.n, 3))

    def step(self, tau_cmd, dt: float) -> np.ndarray:
        tau = np.array(np.broadcast_to(tau_cmd, (self.n, 3)), dtype=float)
        self.tau = tau if self.limits is None else np.clip(tau, -self.limits, self.limits)
        return self.tau

    def drive(self, bmat=None):
        """A one-vessel closure ``drive(tau (3,), dt) -> tau (3,)`` (``bmat`` must be the identity)."""
        limits = self.limits
        return lambda tau, dt: np.asarray(tau, dtype=float) if limits is None else np.clip(tau, -limits, limits)


class ThrusterActuation:
    """Allocation + propeller dynamics; ``thrust`` (n, k) [N] is the MuJoCo motor ctrl per site."""

    kind = "thrusters"

    def __init__(self, layout: ThrusterLayout, n: int = 1, weights=(1.0, 1.0, 1.0), dynamics: bool = True,
                 B=None):
        self.layout = layout
        self.weights = weights
        self.allocator = ThrustAllocator(layout, weights, B)
        self.B = self.allocator.B
        self.dynamics = PropellerDynamics(layout, n) if dynamics else None
        self.reset(n)

    def reset(self, n: int | None = None) -> None:
        self.n = getattr(self, "n", 1) if n is None else int(n)
        self.thrust = np.zeros((self.n, self.layout.k))
        self.thrust_cmd = np.zeros((self.n, self.layout.k))
        if self.dynamics is not None:
            self.dynamics.reset(self.n)

    def step(self, tau_cmd, dt: float) -> np.ndarray:
        """Allocate ``tau_cmd`` (n, 3), advance the propellers by ``dt``; return tau = B f (n, 3)."""
        self.thrust_cmd = self.allocator.allocate(np.broadcast_to(tau_cmd, (self.n, 3)))
        self.thrust = self.thrust_cmd if self.dynamics is None else self.dynamics.step(self.thrust_cmd, dt)
        return self.thrust @ self.B.T

    def drive(self, bmat=None):
        """A one-vessel closure ``drive(tau (3,), dt) -> thrust (k,)`` [N] for the simulator.

        ``bmat`` (3, k) is the simulator's own ctrl -> tau map (read from the MJCF sites); when given
        it replaces B in the allocation, so tau_cmd is reproduced on the model as placed.
        """
        one = ThrusterActuation(self.layout, 1, self.weights, self.dynamics is not None,
                                self.B if bmat is None else bmat)

        def drive(tau, dt):
            one.step(np.asarray(tau, dtype=float).reshape(1, 3), dt)
            return one.thrust[0]
        return drive


@ACTUATORS.register("generalized", build=lambda spec, *, vessel, n=1: GeneralizedActuation(n, spec.limits))
@spec
class GeneralizedSpec:
    """Ideal actuators: the commanded body force [X, Y, N] is applied as it is (the paper's setting)."""

    limits: tuple[float, float, float] | None = field(None, unit="N, N, N m", gt=0,
                                                      doc="per-axis clip of the applied tau; none: unlimited")


def _thrusters(spec: "ThrustersSpec", *, vessel, n: int = 1) -> ThrusterActuation:
    layout = vessel.layout(spec.layout)
    changes = {k: getattr(spec, k) for k in ("time_constant", "rate_limit", "n_max") if getattr(spec, k) is not None}
    return ThrusterActuation(layout.replace(**changes) if changes else layout, n, spec.weights, spec.dynamics)


@ACTUATORS.register("thrusters", build=_thrusters)
@spec
class ThrustersSpec:
    """The vessel's fixed thrusters: thrust allocation under saturation and propeller dynamics."""

    layout: str | None = field(None, doc="one of the vessel's thruster layouts (vessel.toml); none: its first")
    time_constant: float | None = field(None, unit="s", gt=0, doc="shaft-speed lag T_n; none: the layout's")
    rate_limit: float | None = field(None, unit="rev/s^2", gt=0, doc="shaft acceleration limit; none: the layout's")
    n_max: float | None = field(None, unit="rev/s", gt=0, doc="shaft-speed limit; none: the layout's")
    weights: tuple[float, float, float] = field((1.0, 1.0, 1.0), gt=0, doc="allocation weights on X, Y, N")
    dynamics: bool = field(True, doc="first-order propeller dynamics; false: thrust = allocated command")


# --- propellers of a 6-DOF vessel (the Otter: two fixed propellers, shaft-speed commands) ---------

class PropellerAllocation:
    """Fossen's ``otter.controlAllocation`` on a twin-propeller hull (``usv_mj.otter_model.OtterModel``).

    The loop's tau is planar, world z up / body FLU: [X, Y, N_FLU]. With N = -N_FLU (about z down,
    FRD) and Fossen's B = k_pos [[1, 1], [-l1, -l2]]:

        u = B^-1 [X, N],   n_i = sign(u_i) sqrt(|u_i|)                  (k_pos for every u_i: Fossen)
        n_i = -sqrt(|u_i| k_pos / k_neg)  where u_i < 0                  (astern = "k_neg": the exact
                                                                         inverse of T = k_neg |n| n)

    then n_i clipped to [n_min, n_max] (the shaft limits). Y cannot be produced and is ignored.
    ``wrench(n)`` is the thrust wrench of shaft speeds n in the same frame, [T1 + T2, 0, l1 T1 + l2 T2]
    with T = k_pos n |n| (n > 0) or k_neg n |n| (the thrust law of ``otter_model``).
    """

    kind = "propellers"

    def __init__(self, model, astern: str = "k_neg"):
        self.model, self.astern = model, astern
        p = model.params
        self.k_pos, self.k_neg, self.l1, self.l2 = p.k_pos, p.k_neg, model.l1, model.l2
        self.B_inv = np.linalg.inv(p.k_pos * np.array([[1.0, 1.0], [-model.l1, -model.l2]]))
        self.n_min, self.n_max = model.n_min, model.n_max

    def allocate(self, tau) -> np.ndarray:
        """Shaft-speed commands [n1, n2] [rad/s] for one vessel's tau (3,) [N, N, N m], FLU."""
        u = self.B_inv @ np.array([tau[0], -tau[2]])
        n = np.sign(u) * np.sqrt(np.abs(u))
        if self.astern == "k_neg":
            n = np.where(u < 0, -np.sqrt(np.abs(u) * (self.k_pos / self.k_neg)), n)
        return np.clip(n, self.n_min, self.n_max)

    def wrench(self, n) -> np.ndarray:
        """[X, 0, N_FLU] [N, N, N m] of shaft speeds ``n`` (2,) [rad/s] (clipped to the shaft limits)."""
        lo, hi = self.n_min, self.n_max
        n1, n2 = min(max(float(n[0]), lo), hi), min(max(float(n[1]), lo), hi)  # scalar: once per period
        T1 = (self.k_pos if n1 > 0 else self.k_neg) * n1 * abs(n1)
        T2 = (self.k_pos if n2 > 0 else self.k_neg) * n2 * abs(n2)
        return np.array([T1 + T2, 0.0, self.l1 * T1 + self.l2 * T2])

    def drive(self, bmat=None):
        """``drive(tau (3,), dt) -> [n1, n2]``: the allocation (the shaft lag T_n is the MJCF filter's)."""
        return lambda tau, dt: self.allocate(tau)


@ACTUATORS.register("propellers", build=lambda spec, *, vessel, n=1: PropellerAllocation(vessel.hull, spec.astern))
@spec
class PropellersSpec:
    """A 6-DOF vessel's propellers (the Otter's two): tau [X, 0, N] -> shaft-speed commands (Fossen)."""

    vessel_dynamics = ("otter_6dof",)  # the vessel models this kind drives
    astern: Literal["k_neg", "k_pos"] = field(
        "k_neg", doc="coefficient inverting a negative thrust: k_neg (exact inverse) or k_pos (Fossen's otter.py)")
