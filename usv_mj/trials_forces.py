"""The forces of a manoeuvring trial from a vessel's own actuators: the approach surge force X_0,
the hard-over moment N_35 at X_0 and full astern, each the largest the actuators give exactly
(bisection on their allocation: a force is feasible when the allocated actuators reproduce it).

Planar vessels on fixed thrusters (:class:`usv_mj.actuation.ThrustAllocator`, tau = B f); the
Otter-type 6-DOF vessels on their two propellers (:class:`usv_mj.actuation.PropellerAllocation`:
[X, N] -> shaft speeds, clipped to the shaft limits, and back through the thrust law): the steering
moment is differential thrust in both cases.
"""
from __future__ import annotations

import numpy as np

from usv_mj.actuation import PropellerAllocation, ThrustAllocator

__all__ = ["feasibility", "largest", "hard_over"]


def feasibility(definition, layout: str | None):
    """``feasible(tau (3,)) -> bool`` for the vessel's actuators (``layout``: planar thrusters)."""
    if definition.dynamics == "planar_3dof":
        allocator = ThrustAllocator(definition.layout(layout))
        return lambda tau: np.allclose(allocator.allocate(tau)[0] @ allocator.B.T, tau, rtol=0.0, atol=1e-9)
    propellers = PropellerAllocation(definition.hull)
    return lambda tau: np.allclose(propellers.wrench(propellers.allocate(np.asarray(tau, float))), tau,
                                   rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(tau).max())))


def largest(feasible, direction, offset=(0.0, 0.0, 0.0)) -> float:
    """The largest s >= 0 with offset + s * direction feasible, by doubling then bisection."""
    direction, offset = np.asarray(direction, dtype=float), np.asarray(offset, dtype=float)
    lo, hi = 0.0, 1.0
    while feasible(offset + hi * direction) and hi < 1e6:
        lo, hi = hi, 2 * hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(offset + mid * direction) else (lo, mid)
    return lo


def hard_over(feasible, surge_force: float) -> float:
    """N_35 [N m]: the largest steering moment (to port) the actuators give together with X_0."""
    return largest(feasible, [0.0, 0.0, 1.0], [surge_force, 0.0, 0.0])
