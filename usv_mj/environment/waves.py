"""Irregular waves: spectrum, directional spreading, elevation, first-order and mean drift loads.

Sea state (deep water, omega^2 = g k; the NTNU basin is 1.5 m deep, k h > pi for T < 1.4 s):

    zeta(t, p) = sum_j a_j cos(omega_j t - k_j (x cos theta_j + y sin theta_j) + phi_j)

``theta`` is the direction a component travels *towards* (world, x towards y) -- the "going to"
convention shared with current and wind; ``direction_deg = 90`` is a sea running towards +y.

Spectra (DNV-RP-C205, Sec. 3.5.5; Fossen 2021, Sec. 10.2.1), omega [rad/s]:

    S_PM(omega) = 5/16 H_s^2 omega_p^4 omega^-5 exp(-5/4 (omega_p/omega)^4)
    S_J(omega)  = S_PM(omega) gamma^exp(-(omega - omega_p)^2 / (2 sigma^2 omega_p^2)),
                  sigma = 0.07 (omega <= omega_p), 0.09 (omega > omega_p)

each normalised numerically so that 4 sqrt(m0) = H_s exactly (DNV's A_gamma = 1 - 0.287 ln gamma
is good to ~1 %). Spreading D(theta - theta_0): ``"cos2s"`` C(s) cos^(2s)((theta - theta_0)/2)
on (-pi, pi], ``"cos2"`` 2/pi cos^2(theta - theta_0) on |theta - theta_0| < pi/2, or ``"none"``.

Sampling (seeded): the band [0.5, 6] omega_p (it holds > 99.9 % of m0) is cut into N_omega bins of
equal energy and the spreading into N_theta sectors of equal weight; every one of the
N_omega N_theta components gets its own frequency drawn uniformly inside its bin and its own
direction drawn inside its sector (stratified), a uniform random phase, and the amplitude
a = sqrt(2 m0 / (N_omega N_theta)). Distinct frequencies make the record non-periodic and make its
variance converge to m0 (no two directions lock at one frequency).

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
from dataclasses import dataclass, field

import numpy as np

__all__ = ["WaveSpectrum", "BoxHull", "Waves", "make_disturbance", "SPREADINGS", "G"]

G = 9.81  # [m/s^2]
SPREADINGS = ("none", "cos2", "cos2s")
_BAND = (0.5, 6.0)  # sampled band [omega_p]
_GRID = 4001         # points of the numerical CDFs


@dataclass(frozen=True, kw_only=True)
class WaveSpectrum:
    """JONSWAP / Pierson-Moskowitz spectrum S(omega) [m^2 s/rad] (DNV-RP-C205, Sec. 3.5.5).

    ``kind`` "jonswap" or "pm" (gamma = 1); ``hs`` H_s [m] = 4 sqrt(m0); ``tp`` T_p [s] peak
    period; ``gamma`` [-] peak enhancement (JONSWAP, 1 <= gamma <= 7; DNV's default 3.3).
    """

    hs: float
    tp: float
    kind: str = "jonswap"
    gamma: float = 3.3
    _scale: float = field(default=1.0, init=False, repr=False)

    def __post_init__(self):
        if self.kind not in ("jonswap", "pm"):
            raise ValueError(f"waves.spectrum = {self.kind!r}: expected 'jonswap' or 'pm'")
        if not (np.isfinite(self.hs) and self.hs > 0):
            raise ValueError(f"waves.hs = {self.hs!r}: expected a significant wave height > 0 m")
        if not (np.isfinite(self.tp) and self.tp > 0):
            raise ValueError(f"waves.tp = {self.tp!r}: expected a peak period > 0 s")
        if self.kind == "pm":
            object.__setattr__(self, "gamma", 1.0)
        if not 1.0 <= self.gamma <= 7.0:
            raise ValueError(f"waves.gamma = {self.gamma!r}: expected 1 <= gamma <= 7 (DNV-RP-C205)")
        w = np.linspace(0.2, 12.0, 20001) * self.omega_p
        m0 = np.trapezoid(self._shape(w), w)
        object.__setattr__(self, "_scale", self.hs ** 2 / 16.0 / m0)

    @property
    def omega_p(self) -> float:
        return 2.0 * np.pi / self.tp

    def _shape(self, omega):
        w = np.asarray(omega, dtype=float)
        wp = self.omega_p
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            pm = 5.0 / 16.0 * self.hs ** 2 * wp ** 4 * w ** -5.0 * np.exp(-1.25 * (wp / w) ** 4)
            sigma = np.where(w <= wp, 0.07, 0.09)
            peak = self.gamma ** np.exp(-0.5 * ((w - wp) / (sigma * wp)) ** 2)
        return np.where(w > 0, pm * peak, 0.0)

    def density(self, omega) -> np.ndarray:
        """S(omega) [m^2 s/rad], normalised so that int S d omega = H_s^2 / 16."""
        return self._scale * self._shape(omega)


@dataclass(frozen=True, kw_only=True)
class BoxHull:
    """Rectangular box hull for wave loads: ``L``, ``B``, ``T`` [m]; ``rho`` [kg/m^3]; ``g``
    [m/s^2]; ``diffraction`` (c_1, c_2, c_6) [-], the long-wave correction factors."""

    L: float
    B: float
    T: float
    rho: float = 1000.0
    g: float = G
    diffraction: tuple[float, float, float] = (1.0, 1.0, 1.0)
    source: str = ""

    def __post_init__(self):
        for name in ("L", "B", "T", "rho", "g"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"box hull {name} = {value!r}: expected a finite number > 0")
        object.__setattr__(self, "diffraction", tuple(float(c) for c in self.diffraction))

    @classmethod
    def cybership2(cls) -> "BoxHull":
        """CyberShip II as a box of its L = 1.255 m, B = 0.29 m and displacement (fresh water).

        T = m / (rho L B) = 23.8 / (1000 * 1.255 * 0.29) = 0.0654 m keeps rho V = m = 23.8 kg.
        Diffraction factors from the added mass of :meth:`HullParams.cybership2`.
        """
        from usv_mj.hydrodynamics import HullParams
        hull = HullParams.cybership2()
        L, B, rho = 1.255, 0.29, 1000.0
        T = hull.m / (rho * L * B)
        inertia = hull.m * (L * L + B * B) / 12.0
        c = (1.0 - hull.X_udot / hull.m, 1.0 - hull.Y_vdot / hull.m, 1.0 - hull.N_rdot / inertia)
        return cls(L=L, B=B, T=T, rho=rho, diffraction=c,
                   source="box of CyberShip II L, B, displacement; long-wave correction 1 + A_ii/(rho V)")


def _spreading_cdf(spreading, s):
    """(grid, cdf) of the spreading D over the relative direction [rad]."""
    if spreading == "cos2":
        grid = np.linspace(-np.pi / 2, np.pi / 2, _GRID)
        pdf = np.cos(grid) ** 2
    else:
        grid = np.linspace(-np.pi, np.pi, _GRID)
        pdf = np.cos(grid / 2) ** (2 * s)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(grid))])
    return grid, cdf / cdf[-1]


def _sinc_j(u):
    """sin(u)/u and j(u) = (sin u - u cos u)/u^2, with their series for |u| < 1e-2."""
    sin, cos = np.sin(u), np.cos(u)
    small = np.abs(u) < 1e-2
    us = np.where(small, 1.0, u)
    u2 = u * u
    sinc = np.where(small, 1.0 - u2 * (1.0 / 6.0 - u2 / 120.0), sin / us)
    j = np.where(small, u * (1.0 / 3.0 - u2 * (1.0 / 30.0 - u2 / 840.0)), (sin - us * cos) / (us * us))
    return sinc, j


class Waves:
    """An irregular sea and its loads on n box hulls; see the module docstring for the maths.

    Parameters: ``spectrum`` a :class:`WaveSpectrum`; ``direction`` theta_0 [rad] (towards);
    ``spreading`` in :data:`SPREADINGS`; ``s`` [-] the cos-2s exponent; ``n_frequencies``
    N_omega, ``n_directions`` N_theta; ``hull`` a :class:`BoxHull`; ``first_order``, ``drift``
    switch the two load parts.
    """

    def __init__(self, *, spectrum: WaveSpectrum, direction: float = 0.0, spreading: str = "cos2s",
                 s: float = 10.0, n_frequencies: int = 50, n_directions: int = 5, hull: BoxHull | None = None,
                 first_order: bool = True, drift: bool = True, rng: np.random.Generator | None = None):
        if spreading not in SPREADINGS:
            raise ValueError(f"waves.spreading = {spreading!r}: expected one of {', '.join(SPREADINGS)}")
        if not s > 0:
            raise ValueError(f"waves.s = {s!r}: expected a cos-2s exponent > 0")
        self.spectrum, self.direction, self.spreading, self.s = spectrum, float(direction), spreading, float(s)
        self.n_frequencies = int(n_frequencies)
        self.n_directions = 1 if spreading == "none" else int(n_directions)
        self.hull = hull if hull is not None else BoxHull.cybership2()
        self.first_order, self.drift = bool(first_order), bool(drift)
        self.reset(rng if rng is not None else np.random.default_rng(0))

    # -- sampling -------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator) -> None:
        """Draw the components (frequencies, directions, phases) from ``rng``."""
        nw, nd = self.n_frequencies, self.n_directions
        wp = self.spectrum.omega_p
        w = np.linspace(_BAND[0] * wp, _BAND[1] * wp, _GRID)
        dens = self.spectrum.density(w)
        cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(w))])
        m0 = cdf[-1]
        edges = np.interp(np.linspace(0.0, 1.0, nw + 1), cdf / m0, w)
        omega = rng.uniform(edges[:-1, None], edges[1:, None], (nw, nd))
        if self.spreading == "none":
            theta = np.full((nw, nd), self.direction)
        else:
            grid, dcdf = _spreading_cdf(self.spreading, self.s)
            u = (np.arange(nd) + rng.uniform(size=(nw, nd))) / nd
            theta = self.direction + np.interp(u, dcdf, grid)
        phase = rng.uniform(0.0, 2.0 * np.pi, (nw, nd))
        self.set_components(omega.ravel(), theta.ravel(), phase.ravel(),
                             np.full(nw * nd, math.sqrt(2.0 * m0 / (nw * nd))))

    def set_components(self, omega, theta, phase, amplitude) -> None:
        """Use the given components (K,) [rad/s, rad, rad, m] instead of a sampled sea (e.g. a regular wave)."""
        omega, theta, phase, amplitude = (np.atleast_1d(np.asarray(v, dtype=float))
                                          for v in (omega, theta, phase, amplitude))
        h = self.hull
        self.omega, self.theta, self.phase, self.amplitude = omega, theta, phase, amplitude
        self.k = omega ** 2 / h.g
        self._cos, self._sin = np.cos(theta), np.sin(theta)
        self._kx, self._ky = self.k * self._cos, self.k * self._sin
        pressure = h.rho * h.g * amplitude * (1.0 - np.exp(-self.k * h.T))   # rho g a (1 - e^-kT)
        self._fk = pressure * np.array(h.diffraction)[:, None]                # (3, K)
        self._drift = 0.5 * h.rho * h.g * amplitude ** 2 * (1.0 - np.exp(-2.0 * self.k * h.T))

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
        cpsi, spsi = np.cos(eta[:, 2:3]), np.sin(eta[:, 2:3])
        cb = self._cos * cpsi + self._sin * spsi          # cos(theta - psi), (n, K)
        sb = self._sin * cpsi - self._cos * spsi          # sin(theta - psi)
        out = np.zeros((eta.shape[0], 3))
        if self.first_order:
            out += self._first_order(t, eta, cb, sb)
        if self.drift:
            out[:, 0] += (cb * np.abs(cb)) @ self._drift * self.hull.B
            out[:, 1] += (sb * np.abs(sb)) @ self._drift * self.hull.L
        return out

    def _first_order(self, t, eta, cb, sb):
        h = self.hull
        phase = self.omega * t - np.multiply.outer(eta[:, 0], self._kx) \
            - np.multiply.outer(eta[:, 1], self._ky) + self.phase
        sin_c, cos_c = np.sin(phase), np.cos(phase)
        u_l, u_b = self.k * cb * (0.5 * h.L), self.k * sb * (0.5 * h.B)
        (s_l, j_l), (s_b, j_b) = _sinc_j(u_l), _sinc_j(u_b)
        area = (h.L * h.B) * s_l * s_b * sin_c
        out = np.empty((eta.shape[0], 3))
        out[:, 0] = -(cb * area) @ self._fk[0]
        out[:, 1] = -(sb * area) @ self._fk[1]
        arm = (0.5 * h.B * h.L ** 2) * sb * s_b * j_l - (0.5 * h.L * h.B ** 2) * cb * s_l * j_b
        out[:, 2] = (cos_c * arm) @ self._fk[2]
        return out

    def first_order_force(self, t, eta) -> np.ndarray:
        """The Froude-Krylov (+ long-wave diffraction) part alone, ``(n, 3)``."""
        eta = np.atleast_2d(np.asarray(eta, dtype=float))
        cpsi, spsi = np.cos(eta[:, 2:3]), np.sin(eta[:, 2:3])
        return self._first_order(t, eta, self._cos * cpsi + self._sin * spsi, self._sin * cpsi - self._cos * spsi)

    def drift_force(self, eta) -> np.ndarray:
        """The mean drift part alone, ``(n, 3)`` (time-invariant for a given heading)."""
        eta = np.atleast_2d(np.asarray(eta, dtype=float))
        cpsi, spsi = np.cos(eta[:, 2:3]), np.sin(eta[:, 2:3])
        cb = self._cos * cpsi + self._sin * spsi
        sb = self._sin * cpsi - self._cos * spsi
        out = np.zeros((eta.shape[0], 3))
        out[:, 0] = (cb * np.abs(cb)) @ self._drift * self.hull.B
        out[:, 1] = (sb * np.abs(sb)) @ self._drift * self.hull.L
        return out


_KEYS = {"kind", "spectrum", "hs", "tp", "gamma", "direction_deg", "spreading", "s", "n_frequencies",
         "n_directions", "first_order", "drift"}


def _number(spec, key, default, lo, lo_open=True):
    value = spec.get(key, default)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value <= lo if lo_open else value < lo):
        raise ValueError(f"waves.{key} = {value!r}: expected a finite number {'>' if lo_open else '>='} {lo}")
    return value


def make_disturbance(spec: dict, n: int, rng: np.random.Generator) -> Waves:
    """:class:`Waves` from ``{kind="waves", spectrum="jonswap", hs=0.05, tp=1.2, direction_deg=90}``.

    Keys: ``spectrum`` "jonswap" | "pm"; ``hs`` [m]; ``tp`` [s]; ``gamma`` [-]; ``direction_deg``
    [deg], where the sea runs *to* (world, x towards y); ``spreading`` "cos2s" | "cos2" | "none";
    ``s`` [-]; ``n_frequencies``, ``n_directions``; ``first_order``, ``drift`` (booleans).
    ``n`` is accepted for the common signature (the sea is shared by all vessels).
    """
    if spec.get("kind", "waves") != "waves":
        raise ValueError(f"waves.kind = {spec.get('kind')!r}: expected 'waves'")
    unknown = sorted(set(spec) - _KEYS)
    if unknown:
        raise ValueError(f"waves.{unknown[0]} = {spec[unknown[0]]!r}: unknown key, expected one of "
                         f"{', '.join(sorted(_KEYS))}")
    if "hs" not in spec or "tp" not in spec:
        raise ValueError(f"waves: missing {'hs' if 'hs' not in spec else 'tp'}: expected hs [m] and tp [s]")
    kind = spec.get("spectrum", "jonswap")
    if kind not in ("jonswap", "pm"):
        raise ValueError(f"waves.spectrum = {kind!r}: expected 'jonswap' or 'pm'")
    for key in ("n_frequencies", "n_directions"):
        value = spec.get(key, 1)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ValueError(f"waves.{key} = {value!r}: expected an integer >= 1")
    for key in ("first_order", "drift"):
        if not isinstance(spec.get(key, True), bool):
            raise ValueError(f"waves.{key} = {spec[key]!r}: expected true or false")
    spreading = spec.get("spreading", "cos2s")
    if spreading not in SPREADINGS:
        raise ValueError(f"waves.spreading = {spreading!r}: expected one of {', '.join(SPREADINGS)}")
    spectrum = WaveSpectrum(kind=kind, hs=float(_number(spec, "hs", None, 0.0)),
                            tp=float(_number(spec, "tp", None, 0.0)),
                            gamma=float(_number(spec, "gamma", 3.3, 1.0, lo_open=False)))
    direction = math.radians(_number(spec, "direction_deg", 0.0, -math.inf))
    return Waves(spectrum=spectrum, direction=direction, spreading=spreading,
                 s=float(_number(spec, "s", 10.0, 0.0)), n_frequencies=spec.get("n_frequencies", 50),
                 n_directions=spec.get("n_directions", 5), hull=None,
                 first_order=spec.get("first_order", True), drift=spec.get("drift", True), rng=rng)
