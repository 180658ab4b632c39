"""Irregular waves: elevation, first-order and mean drift loads on each vessel's box hull.

The sea (spectrum, spreading, seeded components) is described in
:mod:`usv_mj.environment.wave_spectrum`; deep water, omega^2 = g k, and

    zeta(t, p) = sum_j a_j cos(omega_j t - k_j (x cos theta_j + y sin theta_j) + phi_j)

``theta`` is the direction a component travels *towards* (world, x towards y) -- the "going to"
convention shared with current and wind; ``direction_deg = 90`` is a sea running towards +y.

Loads on a rectangular box hull (length L, beam B, draught T, centred at the body origin):

* first order, Froude-Krylov (undisturbed pressure p = rho g a e^{kz} cos(theta_c - k.r')
  integrated over the box by the divergence theorem), with relative heading beta = theta - psi,
  theta_c the phase at the body origin, s_L = sinc(k cos(beta) L/2), s_B = sinc(k sin(beta) B/2),
  e = 1 - exp(-kT), j(u) = (sin u - u cos u) / u^2:

      X = -rho g a e cos(beta) L B s_L s_B sin(theta_c) * c_1
      Y = -rho g a e sin(beta) L B s_L s_B sin(theta_c) * c_2
      N =  rho g a e cos(theta_c) [sin(beta) B s_B L^2/2 j(k cos(beta) L/2)
                                 - cos(beta) L s_L B^2/2 j(k sin(beta) B/2)] * c_6

  c_i = 1 + A_ii / (displaced-fluid inertia) is the long-wave (G. I. Taylor) diffraction
  correction: for kL -> 0 the exact wave-exciting force on a fixed body is (rho V + A) times the
  fluid acceleration, of which Froude-Krylov is the rho V part. For CyberShip II (A_11 = 2 kg,
  A_22 = 10 kg, A_66 = 1 kg m^2, rho V = 23.8 kg, rho V (L^2+B^2)/12 = 3.29 kg m^2) c = (1.08,
  1.42, 1.30). In short waves this overestimates the exciting force (no shadowing).
* second-order mean drift, Faltinsen's wall-sided short-wave formula (Faltinsen 1990, Sea Loads on
  Ships and Offshore Structures, Ch. 5: F = rho g a^2/2 int_illuminated sin^2(incidence) n dl) per
  side of the rectangular waterline, times a drift coefficient C_d(kT) = 1 - exp(-2 k T): the reflected
  energy fraction of a vertical barrier of draught T (Wiegel's power-transmission theory), so
  C_d -> 1 in short waves (full reflection) and -> 0 in long waves:

      X_d = sum rho g a^2/2 C_d B cos(beta)|cos(beta)|,   Y_d = sum rho g a^2/2 C_d L sin(beta)|sin(beta)|,
      N_d = 0 (a box's illuminated sides are symmetric about the origin).

  Only the mean (sum over components) is modelled, not the slowly varying difference-frequency part.

The phase is evaluated at each vessel's current position, so encounter-frequency effects follow.
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np

from usv_mj.environment.hulls import by_hull, per_hull
from usv_mj.environment.wave_spectrum import G, SAMPLINGS, SPREADINGS, WaveSpectrum, sample_components
from usv_mj.environment.waves6 import StripHull, _sinc_j
from usv_mj.registry import DISTURBANCES
from usv_mj.specs import SpecError, field, spec

__all__ = ["WaveSpectrum", "BoxHull", "Waves", "WavesSpec", "SPREADINGS", "G"]

MAX_FREQUENCIES = 1000   # N_omega of one sea
MAX_DIRECTIONS = 360     # N_theta of one sea
MAX_COMPONENTS = 20_000  # N_omega N_theta: every load evaluation costs (vessels x components) sines


@spec
class BoxHull:
    """Rectangular box hull for wave loads; the vessel definition supplies it."""

    L: float = field(unit="m", gt=0, doc="length")
    B: float = field(unit="m", gt=0, doc="beam")
    T: float = field(unit="m", gt=0, doc="draught")
    rho: float = field(1000.0, unit="kg/m^3", gt=0, doc="water density")
    g: float = field(G, unit="m/s^2", gt=0, doc="gravity")
    diffraction: tuple[float, float, float] = field((1.0, 1.0, 1.0), doc="long-wave correction factors (c_1, c_2, c_6)")
    planar_loads: bool = field(True, doc="apply this box's planar loads (False: a 6-DOF hull's box, whose "
                               "loads come from its strips, environment/waves6.py)")
    source: str = field("", doc="where the numbers come from")

    def check(self) -> None:
        if not isinstance(self.diffraction, tuple):
            raise SpecError("diffraction", self.diffraction, "expected a tuple of 3 numbers (c_1, c_2, c_6)")


class Waves:
    """An irregular sea and its loads on n box hulls; see the module docstring for the maths.

    Parameters: ``spectrum`` a :class:`WaveSpectrum`; ``hull`` the :class:`BoxHull` of every
    vessel (one for all, or a sequence of n: one per row of ``eta`` in the loads; they must share
    ``rho`` and ``g``, the water's); ``direction`` theta_0 [rad] (towards); ``spreading`` in
    :data:`SPREADINGS`; ``s`` [-] the cos-2s exponent; ``n_frequencies`` N_omega,
    ``n_directions`` N_theta; ``sampling`` in :data:`SAMPLINGS` (equal-energy or equal-width
    frequency bins, :mod:`usv_mj.environment.wave_spectrum`); ``first_order``, ``drift`` switch the two load parts.
    """

    effect = "force"  # how it acts (usv_mj.environment.Environment): a body force held over a control period

    def __init__(self, *, spectrum: WaveSpectrum, hull, direction: float = 0.0, spreading: str = "cos2s",
                 s: float = 10.0, n_frequencies: int = 50, n_directions: int = 5,
                 first_order: bool = True, drift: bool = True, rng: np.random.Generator | None = None,
                 sampling: str = "equal_energy"):
        if spreading not in SPREADINGS:
            raise ValueError(f"waves.spreading = {spreading!r}: expected one of {', '.join(SPREADINGS)}")
        if not s > 0:
            raise ValueError(f"waves.s = {s!r}: expected a cos-2s exponent > 0")
        self.spectrum, self.direction, self.spreading, self.s = spectrum, float(direction), spreading, float(s)
        self.n_frequencies = int(n_frequencies)
        if sampling not in SAMPLINGS:
            raise ValueError(f"waves.sampling = {sampling!r}: expected one of {', '.join(SAMPLINGS)}")
        self.sampling = sampling
        self.n_directions = 1 if spreading == "none" else int(n_directions)
        self.hulls, self._hull_rows = by_hull(hull, BoxHull)
        if len({(h.rho, h.g) for h in self.hulls}) != 1:
            raise ValueError(f"waves: the hulls of one sea must share rho and g (the water's), got "
                             f"{sorted({(h.rho, h.g) for h in self.hulls})}")
        self.first_order, self.drift = bool(first_order), bool(drift)
        self.reset(rng if rng is not None else np.random.default_rng(0))

    @property
    def hull(self) -> BoxHull:
        """The hull of every vessel (when they all share one; else see ``hulls``)."""
        if len(self.hulls) != 1:
            raise AttributeError(f"this sea acts on {len(self.hulls)} different hulls: see .hulls")
        return self.hulls[0]

    # -- sampling -------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator) -> None:
        """Draw the components (frequencies, directions, phases) from ``rng``."""
        self.set_components(*sample_components(self.spectrum, self.direction, self.spreading, self.s,
                                               self.n_frequencies, self.n_directions, rng, self.sampling))

    def set_components(self, omega, theta, phase, amplitude) -> None:
        """Use the given components (K,) [rad/s, rad, rad, m] instead of a sampled sea (e.g. a regular wave)."""
        omega, theta, phase, amplitude = (np.atleast_1d(np.asarray(v, dtype=float))
                                          for v in (omega, theta, phase, amplitude))
        water = self.hulls[0]
        self.omega, self.theta, self.phase, self.amplitude = omega, theta, phase, amplitude
        self.k = omega ** 2 / water.g
        self._cos, self._sin = np.cos(theta), np.sin(theta)
        self._kx, self._ky = self.k * self._cos, self.k * self._sin
        self._fk, self._drift = [], []
        for h in self.hulls:
            pressure = h.rho * h.g * amplitude * (1.0 - np.exp(-self.k * h.T))   # rho g a (1 - e^-kT)
            self._fk.append(pressure * np.array(h.diffraction)[:, None])         # (3, K)
            self._drift.append(0.5 * h.rho * h.g * amplitude ** 2 * (1.0 - np.exp(-2.0 * self.k * h.T)))

    @property
    def n_components(self) -> int:
        return self.omega.size

    def step(self, dt: float) -> None:
        """No state to advance: the sea is a pure function of time."""

    # -- kinematics -----------------------------------------------------------------------------
    def elevation(self, t, xy, chunk: int = 4096) -> np.ndarray:
        """zeta [m] at times ``t`` [s] and points ``xy`` [m] ``(..., 2)``, broadcast together."""
        t = np.asarray(t, dtype=float)
        xy = np.asarray(xy, dtype=float)
        shape = np.broadcast_shapes(t.shape, xy.shape[:-1])
        tt = np.broadcast_to(t, shape).ravel()
        x = np.broadcast_to(xy[..., 0], shape).ravel()
        y = np.broadcast_to(xy[..., 1], shape).ravel()
        out = np.empty(tt.size)
        for i in range(0, tt.size, chunk):
            sl = slice(i, i + chunk)
            arg = np.multiply.outer(tt[sl], self.omega) - np.multiply.outer(x[sl], self._kx) \
                - np.multiply.outer(y[sl], self._ky) + self.phase
            out[sl] = np.cos(arg) @ self.amplitude
        return out.reshape(shape)

    def surface_mesh(self, t: float, extent, resolution):
        """Heightfield (X, Y, Z) [m], each ``(ny, nx)``, over ``extent`` (x_min, x_max, y_min, y_max).

        ``resolution`` is the number of points per axis (int) or ``(nx, ny)``.
        """
        nx, ny = (resolution, resolution) if np.isscalar(resolution) else resolution
        x0, x1, y0, y1 = extent
        X, Y = np.meshgrid(np.linspace(x0, x1, int(nx)), np.linspace(y0, y1, int(ny)))
        return X, Y, self.elevation(t, np.stack([X, Y], axis=-1))

    # -- loads ----------------------------------------------------------------------------------
    def force(self, t, eta, nu=None) -> np.ndarray:
        """Body-frame wave load [N, N, N m], shape ``(n, 3)``: first order + mean drift.

        ``nu`` is accepted for the common signature (the loads here do not depend on it).
        """
        eta = np.atleast_2d(np.asarray(eta, dtype=float))
        return per_hull(self._hull_rows, len(eta), lambda rows, i: self._force(t, eta[rows], i))

    def first_order_force(self, t, eta) -> np.ndarray:
        """The Froude-Krylov (+ long-wave diffraction) part alone, ``(n, 3)``."""
        eta = np.atleast_2d(np.asarray(eta, dtype=float))
        return per_hull(self._hull_rows, len(eta),
                        lambda rows, i: self._first_order(t, eta[rows], *self._relative(eta[rows]), i))

    def drift_force(self, eta) -> np.ndarray:
        """The mean drift part alone, ``(n, 3)`` (time-invariant for a given heading)."""
        eta = np.atleast_2d(np.asarray(eta, dtype=float))
        return per_hull(self._hull_rows, len(eta),
                        lambda rows, i: self._add_drift(np.zeros((len(eta[rows]), 3)), *self._relative(eta[rows]), i))

    def _relative(self, eta):
        """cos and sin of the relative headings theta - psi, each (n, K)."""
        cpsi, spsi = np.cos(eta[:, 2:3]), np.sin(eta[:, 2:3])
        return self._cos * cpsi + self._sin * spsi, self._sin * cpsi - self._cos * spsi

    def _force(self, t, eta, i):
        if not self.hulls[i].planar_loads:  # a 6-DOF hull: its wrench is force6's, not computed here
            return np.zeros((eta.shape[0], 3))
        cb, sb = self._relative(eta)
        out = np.zeros((eta.shape[0], 3))
        if self.first_order:
            out += self._first_order(t, eta, cb, sb, i)
        if self.drift:
            self._add_drift(out, cb, sb, i)
        return out

    def _add_drift(self, out, cb, sb, i):
        h = self.hulls[i]
        out[:, 0] += (cb * np.abs(cb)) @ self._drift[i] * h.B
        out[:, 1] += (sb * np.abs(sb)) @ self._drift[i] * h.L
        return out

    def _first_order(self, t, eta, cb, sb, i):
        h, fk = self.hulls[i], self._fk[i]
        phase = self.omega * t - np.multiply.outer(eta[:, 0], self._kx) \
            - np.multiply.outer(eta[:, 1], self._ky) + self.phase
        sin_c, cos_c = np.sin(phase), np.cos(phase)
        u_l, u_b = self.k * cb * (0.5 * h.L), self.k * sb * (0.5 * h.B)
        (s_l, j_l), (s_b, j_b) = _sinc_j(u_l), _sinc_j(u_b)
        area = (h.L * h.B) * s_l * s_b * sin_c
        out = np.empty((eta.shape[0], 3))
        out[:, 0] = -(cb * area) @ fk[0]
        out[:, 1] = -(sb * area) @ fk[1]
        arm = (0.5 * h.B * h.L ** 2) * sb * s_b * j_l - (0.5 * h.L * h.B ** 2) * cb * s_l * j_b
        out[:, 2] = (cos_c * arm) @ fk[2]
        return out


# -- the "waves" kind ------------------------------------------------------------------------------
def _build(w: "WavesSpec", *, n, rng, hulls) -> Waves:
    if len(hulls) != n:
        raise ValueError(f"waves: {len(hulls)} hulls for {n} vessels")
    spectrum = WaveSpectrum(kind=w.spectrum, hs=w.hs, tp=w.tp, gamma=w.gamma)
    boxes = [h.waves.box(BoxHull) if isinstance(h.waves, StripHull) else h.waves for h in hulls]  # 6-DOF: force6
    return Waves(spectrum=spectrum, direction=math.radians(w.direction_deg), spreading=w.spreading, s=w.s,
                 n_frequencies=w.n_frequencies, n_directions=w.n_directions, hull=boxes,
                 first_order=w.first_order, drift=w.drift, rng=rng, sampling=w.sampling)


@DISTURBANCES.register("waves", build=_build)
@spec
class WavesSpec:
    """An irregular sea shared by the vessels, with its loads on each vessel's own box hull."""

    effect = "force"
    hs: float = field(unit="m", gt=0, doc="significant wave height H_s = 4 sqrt(m0)")
    tp: float = field(unit="s", gt=0, doc="peak period T_p")
    spectrum: Literal["jonswap", "pm"] = field("jonswap", doc="JONSWAP or Pierson-Moskowitz (DNV-RP-C205 3.5.5)")
    gamma: float = field(3.3, ge=1, le=7, doc="JONSWAP peak enhancement (ignored by pm)")
    direction_deg: float = field(0.0, unit="deg", doc="mean direction the sea runs to (world, from x towards y)")
    spreading: Literal["none", "cos2", "cos2s"] = field("cos2s", doc="directional spreading function")
    s: float = field(10.0, gt=0, doc="cos-2s spreading exponent")
    n_frequencies: int = field(50, ge=1, le=MAX_FREQUENCIES, doc="N_omega frequency bins over [0.5, 6] omega_p")
    n_directions: int = field(5, ge=1, le=MAX_DIRECTIONS, doc="N_theta spreading sectors (1 with spreading none)")
    first_order: bool = field(True, doc="apply the first-order (Froude-Krylov + long-wave diffraction) load")
    drift: bool = field(True, doc="apply the mean drift load")
    sampling: Literal["equal_energy", "equal_spacing"] = field(
        "equal_energy", doc="frequency bins of equal energy (a = sqrt(2 m0 / N)) or of equal width d omega = "
        "5.5 omega_p / N_omega with a = sqrt(2 S d omega / N_theta) (response statistics; the record repeats "
        "after about 2 pi / d omega s), each component's frequency drawn inside its bin")

    def check(self) -> None:
        if self.n_frequencies * self.n_directions > MAX_COMPONENTS:
            raise SpecError("n_directions", self.n_directions,
                            f"expected n_frequencies x n_directions <= {MAX_COMPONENTS} components "
                            f"(n_frequencies = {self.n_frequencies})")
