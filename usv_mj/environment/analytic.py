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


# The paper's disturbances (Li et al. 2023, sec. 4). Text extraction lost the minus signs, the
# fraction bars and the vector layout; the reading below is argued in docs/paper.md (d_leader,
# d_follower), with the alternatives. cos(x - pi/2) = sin(x) keeps every term a cosine.
_PI = np.pi


def paper_leader() -> HarmonicDisturbance:
    """d_leader(t) = [4 cos(pi t/10 - pi/4) - sin(pi t/5 + pi/4),
                      6 cos(pi t/5 + pi/6) + 0.2 t,
                      0.05 t]   [m/s^2, m/s^2, rad/s^2] (reading of sec. 4, docs/paper.md)."""
    return HarmonicDisturbance(
        ramp=[0.0, 0.2, 0.05],
        amplitude=[[4.0, -1.0], [6.0, 0.0], [0.0, 0.0]],
        omega=[[_PI / 10, _PI / 5], [_PI / 5, 0.0], [0.0, 0.0]],
        phase=[[-_PI / 4, _PI / 4 - _PI / 2], [_PI / 6, 0.0], [0.0, 0.0]],
    )


def paper_follower() -> HarmonicDisturbance:
    """d_follower(t) = [4 cos(3 pi t/20 + pi/6) - 2, 6 sin(pi t/4 + pi/6), 0.2]
    [m/s^2, m/s^2, rad/s^2] (reading of sec. 4, docs/paper.md)."""
    return HarmonicDisturbance(
        offset=[-2.0, 0.0, 0.2],
        amplitude=[[4.0], [6.0], [0.0]],
        omega=[[3 * _PI / 20], [_PI / 4], [0.0]],
        phase=[[_PI / 6], [_PI / 6 - _PI / 2], [0.0]],
    )


def constant(vec) -> HarmonicDisturbance:
    """d(t) = vec [m/s^2, m/s^2, rad/s^2], world frame."""
    vec = np.asarray(vec, dtype=float)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ValueError(f"disturbance.value = {vec.tolist()!r}: expected 3 finite numbers [m/s^2, m/s^2, rad/s^2]")
    return HarmonicDisturbance(offset=vec)


def sinusoids(amplitude, omega, phase=None, *, offset=(0.0, 0.0, 0.0), ramp=(0.0, 0.0, 0.0)) -> HarmonicDisturbance:
    """d_j(t) = offset_j + ramp_j t + sum_k amplitude_jk cos(omega_jk t + phase_jk).

    ``amplitude`` [m/s^2 or rad/s^2], ``omega`` [rad/s], ``phase`` [rad]: shape (3,) (one
    harmonic per axis) or (3, K); ``phase`` defaults to zero.
    """
    amplitude = np.asarray(amplitude, dtype=float)
    amplitude = amplitude.reshape(3, -1) if amplitude.ndim == 1 else amplitude
    omega = np.broadcast_to(np.asarray(omega, dtype=float).reshape(amplitude.shape[0], -1)
                            if np.ndim(omega) else omega, amplitude.shape)
    phase = np.zeros_like(amplitude) if phase is None else np.broadcast_to(
        np.asarray(phase, dtype=float).reshape(amplitude.shape[0], -1) if np.ndim(phase) else phase, amplitude.shape)
    for name, value in (("amplitude", amplitude), ("omega", omega), ("phase", phase)):
        if not np.all(np.isfinite(value)):
            raise ValueError(f"disturbance.{name} = {np.asarray(value).tolist()!r}: expected finite numbers")
    return HarmonicDisturbance(offset=offset, ramp=ramp, amplitude=amplitude, omega=np.array(omega), phase=np.array(phase))
