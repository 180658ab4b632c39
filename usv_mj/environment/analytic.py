"""Analytic disturbances: world-frame accelerations d(t) that the simulator's kernel evaluates exactly.

The paper (eq. 6) writes the external disturbance as delta = M R(psi)^T d(t): a body-frame force
whose contribution to eta'' is exactly d(t). Every analytic disturbance here is of the form

    d_j(t) = offset_j + ramp_j t + sum_k amplitude_jk cos(omega_jk t + phase_jk),   j = x, y, psi

so the MuJoCo coupling can evaluate it at every Runge-Kutta stage (no sample-and-hold error).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, kw_only=True)
class HarmonicDisturbance:
    """d(t) [m/s^2, m/s^2, rad/s^2] in the world frame; ``amplitude``, ``omega`` [rad/s] and
    ``phase`` [rad] have shape (3, K) (K harmonics per axis, zero-padded)."""

    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ramp: np.ndarray = field(default_factory=lambda: np.zeros(3))
    amplitude: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))
    omega: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))
    phase: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))

    def __post_init__(self):
        for name in ("offset", "ramp"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float).reshape(3))
        shapes = set()
        for name in ("amplitude", "omega", "phase"):
            value = np.atleast_2d(np.asarray(getattr(self, name), dtype=float))
            object.__setattr__(self, name, value)
            shapes.add(value.shape)
        if len(shapes) != 1 or next(iter(shapes))[0] != 3:
            raise ValueError(f"amplitude, omega and phase must share a shape (3, K); got {sorted(shapes)}")

    @property
    def n_harmonics(self) -> int:
        return self.amplitude.shape[1]

    def acceleration(self, t) -> np.ndarray:
        """d(t), shape ``np.shape(t) + (3,)``."""
        t = np.asarray(t, dtype=float)[..., None, None]
        waves = (self.amplitude * np.cos(self.omega * t + self.phase)).sum(-1)
        return self.offset + self.ramp * t[..., 0] + waves

    def force(self, t, psi, mass_matrix) -> np.ndarray:
        """delta = M R(psi)^T d(t), the body-frame force [N, N, N m] (paper eq. 6)."""
        from usv_mj.hydrodynamics import rotation
        d = self.acceleration(t)
        return np.einsum("...ij,...kj,...k->...i", mass_matrix, rotation(psi), d)


NONE = HarmonicDisturbance()
