"""Analytic disturbances: world-frame accelerations d(t) that the simulator's kernel evaluates exactly.

The paper (eq. 6) writes the external disturbance as delta = M R(psi)^T d(t): a body-frame force
whose contribution to eta'' is exactly d(t). Every analytic disturbance here is of the form

    d_j(t) = offset_j + ramp_j t + sum_k amplitude_jk cos(omega_jk t + phase_jk),   j = x, y, psi

so the MuJoCo coupling can evaluate it at every Runge-Kutta stage (no sample-and-hold error).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usv_mj import specs
from usv_mj.registry import DISTURBANCES
from usv_mj.specs import SpecError, spec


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


# -- the analytic kinds: d(t) in closed form, built into a HarmonicDisturbance ----------------------
MAX_HARMONICS = 1000  # harmonics per axis of a sinusoids spec (each costs a cosine per RK stage)
_ACCEL = "m/s^2, m/s^2, rad/s^2"
Vector3 = tuple[float, float, float]
Rows3 = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]  # (3, K): K harmonics per axis


@DISTURBANCES.register("none", build=lambda s, *, n, rng, hulls: None)
@spec
class NoDisturbanceSpec:
    """No disturbance: d(t) = 0."""

    effect = "analytic"


@DISTURBANCES.register("paper_leader", build=lambda s, *, n, rng, hulls: paper_leader())
@spec
class PaperLeaderSpec:
    """The paper's d_leader(t) (Li et al. 2023, sec. 4; reading in docs/paper.md)."""

    effect = "analytic"


@DISTURBANCES.register("paper_follower", build=lambda s, *, n, rng, hulls: paper_follower())
@spec
class PaperFollowerSpec:
    """The paper's d_follower(t) (Li et al. 2023, sec. 4; reading in docs/paper.md)."""

    effect = "analytic"


@DISTURBANCES.register("constant", build=lambda s, *, n, rng, hulls: constant(s.vec))
@spec
class ConstantSpec:
    """A constant world-frame d(t) = vec."""

    effect = "analytic"
    vec: Vector3 = specs.field(unit=_ACCEL, doc="d [x, y, psi], world frame")


def _row_lengths(value) -> tuple[int, ...]:
    """K of each axis of a (3,) or (3, K) value; () for a scalar."""
    if not isinstance(value, tuple):
        return ()
    return tuple(len(v) if isinstance(v, tuple) else 1 for v in value)


def _build_sinusoids(s: "SinusoidsSpec", *, n, rng, hulls) -> HarmonicDisturbance:
    return sinusoids(s.amplitude, s.omega, s.phase, offset=s.offset, ramp=s.ramp)


@DISTURBANCES.register("sinusoids", build=_build_sinusoids)
@spec
class SinusoidsSpec:
    """d_j(t) = offset_j + ramp_j t + sum_k amplitude_jk cos(omega_jk t + phase_jk), j = x, y, psi.

    ``amplitude`` is 3 numbers (one harmonic per axis) or 3 rows of K; ``omega`` and ``phase`` are
    one number, 3 numbers (one per axis) or 3 rows of K (or of 1), broadcast to ``amplitude``.
    """

    effect = "analytic"
    amplitude: Vector3 | Rows3 = specs.field(unit=_ACCEL, doc="amplitudes, (3,) or (3, K)")
    omega: float | Vector3 | Rows3 = specs.field(unit="rad/s", doc="angular frequencies, broadcast to amplitude")
    phase: float | Vector3 | Rows3 | None = specs.field(None, unit="rad", doc="phases (none: zero)")
    offset: Vector3 = specs.field((0.0, 0.0, 0.0), unit=_ACCEL, doc="constant part")
    ramp: Vector3 = specs.field((0.0, 0.0, 0.0), unit="m/s^3, m/s^3, rad/s^3", doc="slope of the linear part")

    def check(self) -> None:
        rows = _row_lengths(self.amplitude)
        if len(set(rows)) != 1 or not rows[0] <= MAX_HARMONICS:
            raise SpecError("amplitude", self.amplitude,
                            f"expected 3 rows of one length K <= {MAX_HARMONICS} (harmonics per axis)")
        for name in ("omega", "phase"):
            if any(k not in (1, rows[0]) for k in _row_lengths(getattr(self, name))):
                raise SpecError(name, getattr(self, name),
                                f"expected a number, 3 numbers or 3 rows of 1 or {rows[0]} (amplitude's K)")
