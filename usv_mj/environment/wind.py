"""Wind: mean wind plus gusts, and the loads it puts on a small craft (Fossen 2021, Sec. 10.1).

Wind field (shared by the fleet, uniform in space, gusts along the mean direction):

    V_w(t) = V_bar + v_g(t),  direction beta_w   (where the air goes *to*, world x towards y)

Gusts, one of
  * ``"harris"`` / ``"norsok"``: the spectrum S(f) [m^2/s^2/Hz] sampled into K harmonics,
        v_g(t) = sum_k a_k cos(2 pi f_k t + phi_k),   a_k = sqrt(2 int_{bin k} S(f) df),
    with log-spaced bins over [f_min, f_max], f_k drawn uniformly inside its bin (no common period)
    and phi_k ~ U(0, 2 pi). The default band [1e-3, 2] Hz keeps 87 % (Harris, 5 m/s) of the gust
    variance; slower fluctuations (periods > 17 min) act as part of the mean over a run. This is the
    default gust representation because v_g is then a pure function of t: the
    simulator may evaluate it at every Runge-Kutta stage with no sample-and-hold error (like
    :mod:`usv_mj.environment.analytic`), runs are bit-reproducible, and the spectrum is exact by
    construction (variance = int S over the band).
      - Harris (Fossen 2021, Sec. 10.1.1; DNV-RP-C205, Sec. 2.3): S(f) = 4 kappa L V_bar /
        (2 + (L f / V_bar)^2)^(5/6), L = 1800 m, kappa = 0.0026 (surface drag coefficient).
      - NORSOK N-003 (Fossen 2021, Sec. 10.1.1): S(f) = 320 (V_bar/10)^2 (z/10)^0.45 /
        (1 + x^n)^(5/(3n)), x = 172 f (z/10)^(2/3) (V_bar/10)^(-3/4), n = 0.468, z [m] height.
  * ``"gauss_markov"``: v_g' = -v_g / T_g + w, stationary std sigma_g, advanced by ``step`` with
    the exact discretization (cheap, Markov; the spectrum is Lorentzian, not a wind spectrum).
  * ``"none"``.

Loads (Fossen 2021, Sec. 10.1.2, for general ships and small craft), written in this
package's frame (z up, y to port), relative to the hull's motion over ground:

    u_rw = u - u_w,  v_rw = v - v_w,  [u_w, v_w] = R(psi)^T V_w [cos beta_w, sin beta_w]
    V_rw = |(u_rw, v_rw)|,  gamma_rw = atan2(v_rw, u_rw),  q = rho_a V_rw^2 / 2
    X = -q c_x cos(gamma_rw) A_F,  Y = -q c_y sin(gamma_rw) A_L,  N = -q c_n sin(2 gamma_rw) A_L L_oa

(Fossen's NED forms C_X = -c_x cos, C_Y = c_y sin, C_N = c_n sin 2gamma, mirrored y -> -y.) A hull
moving through still air is always dragged backwards against its motion (X u_rw <= 0, Y v_rw <= 0).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Literal, get_args

import numpy as np

from usv_mj.environment.hulls import by_hull, per_hull
from usv_mj.registry import DISTURBANCES
from usv_mj.specs import SpecError, field, spec

__all__ = ["WindLoadParams", "harris_spectrum", "norsok_spectrum", "Wind", "WindSpec", "GUST_MODELS"]

GustModel = Literal["none", "harris", "norsok", "gauss_markov"]
GUST_MODELS = get_args(GustModel)
MAX_HARMONICS = 10_000  # gust harmonics of one wind (each costs a cosine per evaluation)


@spec
class WindLoadParams:
    """Wind-load data of one hull (Fossen 2021, Sec. 10.1.2); the vessel definition supplies it."""

    A_F: float = field(unit="m^2", ge=0, doc="frontal projected area above the waterline")
    A_L: float = field(unit="m^2", ge=0, doc="lateral projected area above the waterline")
    L_oa: float = field(unit="m", ge=0, doc="length overall")
    c_x: float = field(0.70, ge=0, doc="surge wind coefficient (Fossen: small craft 0.50-0.90)")
    c_y: float = field(0.80, ge=0, doc="sway wind coefficient (Fossen: small craft 0.70-0.95)")
    c_n: float = field(0.10, ge=0, doc="yaw wind coefficient (Fossen: small craft 0.05-0.20)")
    rho_air: float = field(1.225, unit="kg/m^3", ge=0, doc="air density")
    H_F: float = field(0.0, unit="m", ge=0, doc="6-DOF: height of A_F's centroid above the coordinate origin, where "
                                                 "the surge load acts (its trim moment; 0: none)")
    H_L: float = field(0.0, unit="m", ge=0, doc="6-DOF: height of A_L's centroid above the coordinate origin, where "
                                                 "the sway load acts (its heel moment; 0: none)")
    source: str = field("", doc="where the numbers come from")


def harris_spectrum(f, mean_speed, length=1800.0, kappa=0.0026) -> np.ndarray:
    """Harris gust spectrum S(f) [m^2/s^2/Hz] at frequency ``f`` [Hz] (Fossen 2021, Sec. 10.1.1)."""
    f = np.asarray(f, dtype=float)
    return 4.0 * kappa * length * mean_speed / (2.0 + (length * f / mean_speed) ** 2) ** (5.0 / 6.0)


def norsok_spectrum(f, mean_speed, height=10.0) -> np.ndarray:
    """NORSOK N-003 gust spectrum S(f) [m^2/s^2/Hz] (Fossen 2021, Sec. 10.1.1), ``height`` z [m]."""
    f = np.asarray(f, dtype=float)
    n = 0.468
    x = 172.0 * f * (height / 10.0) ** (2.0 / 3.0) * (mean_speed / 10.0) ** -0.75
    return 320.0 * (mean_speed / 10.0) ** 2 * (height / 10.0) ** 0.45 / (1.0 + x ** n) ** (5.0 / (3.0 * n))


def _bin_integrals(spectrum, edges, points=32):
    """int S over each [edges[i], edges[i+1]] by the trapezoid rule on a log grid inside each bin."""
    grid = np.exp(np.linspace(np.log(edges[:-1]), np.log(edges[1:]), points, axis=-1))
    return np.trapezoid(spectrum(grid), grid, axis=-1)


class Wind:
    """Mean wind plus gusts, and the body-frame load on n hulls.

    Parameters: ``speed`` V_bar [m/s], ``direction`` beta_w [rad] (air goes towards), ``hull`` the
    :class:`WindLoadParams` of every vessel (one for all, or a sequence of n: one per row of
    ``eta`` in :meth:`force`), ``gusts`` one of :data:`GUST_MODELS`, ``n_harmonics`` K,
    ``frequency_band`` (f_min, f_max) [Hz], ``height`` z [m] (NORSOK), ``time_constant`` T_g [s]
    and ``gust_sigma`` sigma_g [m/s] (Gauss-Markov).
    """

    effect = "force"  # how it acts (usv_mj.environment.Environment): a body force held over a control period

    def __init__(self, *, speed, direction, hull, gusts="none", n_harmonics=200,
                 frequency_band=(1e-3, 2.0), height=10.0, time_constant=10.0, gust_sigma=None,
                 rng=None):
        if gusts not in GUST_MODELS:
            raise ValueError(f"wind.gusts = {gusts!r}: expected one of {', '.join(GUST_MODELS)}")
        if gusts in ("harris", "norsok") and speed <= 0:
            raise ValueError(f"wind.speed = {speed!r}: the {gusts} spectrum needs a mean speed > 0 m/s")
        self.speed, self.direction, self.gusts = float(speed), float(direction), gusts
        self.hulls, self._hull_rows = by_hull(hull, WindLoadParams)
        self.n_harmonics, self.frequency_band, self.height = int(n_harmonics), frequency_band, height
        self.time_constant = float(time_constant)
        # Default GM intensity: the Harris variance 4 kappa * 1.669 V^2 (sigma ~ 0.13 V_bar).
        self.gust_sigma = 0.132 * self.speed if gust_sigma is None else float(gust_sigma)
        self.amplitude = self.frequency = self.phase = np.zeros(0)
        self._gm = 0.0
        self.reset(rng if rng is not None else np.random.default_rng(0))

    @property
    def hull(self) -> WindLoadParams:
        """The hull of every vessel (when they all share one; else see ``hulls``)."""
        if len(self.hulls) != 1:
            raise AttributeError(f"this wind acts on {len(self.hulls)} different hulls: see .hulls")
        return self.hulls[0]

    def spectrum(self, f) -> np.ndarray:
        """The gust spectrum S(f) [m^2/s^2/Hz] of this wind (zero for ``none``/``gauss_markov``)."""
        if self.gusts == "harris":
            return harris_spectrum(f, self.speed)
        if self.gusts == "norsok":
            return norsok_spectrum(f, self.speed, self.height)
        return np.zeros(np.shape(f))

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the harmonics (or the stationary Gauss-Markov state); keep ``rng`` for ``step``."""
        self._rng = rng
        if self.gusts in ("harris", "norsok"):
            k = self.n_harmonics
            edges = np.geomspace(*self.frequency_band, k + 1)
            self.amplitude = np.sqrt(2.0 * _bin_integrals(self.spectrum, edges))
            self.frequency = np.exp(rng.uniform(np.log(edges[:-1]), np.log(edges[1:])))
            self.phase = rng.uniform(0.0, 2.0 * np.pi, k)
            self._omega = 2.0 * np.pi * self.frequency
        elif self.gusts == "gauss_markov":
            self._gm = float(rng.standard_normal() * self.gust_sigma)

    def step(self, dt: float) -> None:
        """Advance the Gauss-Markov gust by ``dt`` [s] exactly (harmonic gusts need no state)."""
        if self.gusts != "gauss_markov" or dt <= 0:
            return
        phi = math.exp(-dt / self.time_constant)
        self._gm = phi * self._gm + self.gust_sigma * math.sqrt(1.0 - phi * phi) * self._rng.standard_normal()

    def gust(self, t) -> np.ndarray:
        """v_g(t) [m/s], shape ``np.shape(t)``."""
        t = np.asarray(t, dtype=float)
        if self.gusts in ("harris", "norsok"):
            return np.cos(t[..., None] * self._omega + self.phase) @ self.amplitude
        if self.gusts == "gauss_markov":
            return np.full(t.shape, self._gm)
        return np.zeros(t.shape)

    def velocity(self, t) -> np.ndarray:
        """World-frame wind velocity [m/s], shape ``(2,)`` (uniform over the basin)."""
        v = self.speed + float(self.gust(t))
        return v * np.array([math.cos(self.direction), math.sin(self.direction)])

    def force(self, t, eta, nu) -> np.ndarray:
        """Body-frame wind load tau_wind [N, N, N m], shape ``(n, 3)`` for ``eta``, ``nu`` ``(n, 3)``."""
        eta, nu = np.asarray(eta, dtype=float), np.asarray(nu, dtype=float)
        vw = self.velocity(t)
        c, s = np.cos(eta[..., 2]), np.sin(eta[..., 2])
        u_rw = nu[..., 0] - (c * vw[0] + s * vw[1])
        v_rw = nu[..., 1] - (-s * vw[0] + c * vw[1])
        return per_hull(self._hull_rows, len(eta), lambda rows, i: _load(self.hulls[i], u_rw[rows], v_rw[rows]))


def _load(h: WindLoadParams, u_rw, v_rw) -> np.ndarray:
    """tau_wind [N, N, N m] on hull ``h`` from the relative wind (u_rw, v_rw) [m/s], shape (..., 3)."""
    # q cos(gamma) = rho/2 V_rw u_rw, q sin(gamma) = rho/2 V_rw v_rw, q sin(2 gamma) = rho u_rw v_rw:
    # no trigonometry, and exactly dissipative in still air.
    half_rho = 0.5 * h.rho_air
    speed = np.sqrt(u_rw * u_rw + v_rw * v_rw)
    out = np.empty(u_rw.shape + (3,))
    out[..., 0] = -half_rho * h.c_x * h.A_F * speed * u_rw
    out[..., 1] = -half_rho * h.c_y * h.A_L * speed * v_rw
    out[..., 2] = -h.rho_air * h.c_n * h.A_L * h.L_oa * u_rw * v_rw
    return out


# -- the "wind" kind ------------------------------------------------------------------------------
_HULL_KEYS = ("A_F", "A_L", "L_oa", "c_x", "c_y", "c_n")


def _build(s: "WindSpec", *, n, rng, hulls) -> Wind:
    if len(hulls) != n:
        raise ValueError(f"wind: {len(hulls)} hulls for {n} vessels")
    return Wind(speed=s.speed, direction=math.radians(s.direction_deg), gusts=s.gusts,
                hull=[s.load_params(h.wind) for h in hulls], n_harmonics=s.n_harmonics,
                frequency_band=(s.f_min, s.f_max), height=s.height, time_constant=s.time_constant,
                gust_sigma=s.gust_sigma, rng=rng)


@DISTURBANCES.register("wind", build=_build)
@spec
class WindSpec:
    """Mean wind and gusts (Fossen 2021, Sec. 10.1), a body force on each vessel's own hull.

    ``A_F`` ... ``c_n`` override the hull's wind-load data (every vessel of this wind).
    """

    effect = "force"
    speed: float = field(0.0, unit="m/s", ge=0, doc="mean wind speed V_bar")
    direction_deg: float = field(0.0, unit="deg", doc="direction the air goes to (world, from x towards y)")
    gusts: GustModel = field("none", doc="gust model: spectral harmonics (harris, norsok), gauss_markov or none")
    n_harmonics: int = field(200, ge=1, le=MAX_HARMONICS, doc="K harmonics of a spectral gust model")
    f_min: float = field(1e-3, unit="Hz", gt=0, doc="lower end of the sampled gust band")
    f_max: float = field(2.0, unit="Hz", gt=0, doc="upper end of the sampled gust band (> f_min)")
    height: float = field(10.0, unit="m", gt=0, doc="height z of the NORSOK spectrum")
    time_constant: float = field(10.0, unit="s", gt=0, doc="T_g of the Gauss-Markov gust")
    gust_sigma: float | None = field(None, unit="m/s", ge=0,
                                     doc="sigma_g of the Gauss-Markov gust (none: 0.132 V_bar, Harris's intensity)")
    A_F: float | None = field(None, unit="m^2", ge=0, doc="frontal area (none: the vessel's)")
    A_L: float | None = field(None, unit="m^2", ge=0, doc="lateral area (none: the vessel's)")
    L_oa: float | None = field(None, unit="m", ge=0, doc="length overall (none: the vessel's)")
    c_x: float | None = field(None, ge=0, doc="surge coefficient (none: the vessel's)")
    c_y: float | None = field(None, ge=0, doc="sway coefficient (none: the vessel's)")
    c_n: float | None = field(None, ge=0, doc="yaw coefficient (none: the vessel's)")

    def check(self) -> None:
        if self.gusts in ("harris", "norsok") and not self.speed > 0:
            raise SpecError("speed", self.speed, f"expected a number > 0 with gusts = {self.gusts!r}")
        if not self.f_max > self.f_min:
            raise SpecError("f_max", self.f_max, f"expected a number > f_min = {self.f_min:g}")

    def load_params(self, base: WindLoadParams) -> WindLoadParams:
        """``base`` (a vessel's wind-load data) with this spec's overrides."""
        overrides = {k: getattr(self, k) for k in _HULL_KEYS if getattr(self, k) is not None}
        if not overrides:
            return base
        source = "scenario" if {"A_F", "A_L", "L_oa"} & set(overrides) else base.source
        return dataclasses.replace(base, **overrides, source=source)
