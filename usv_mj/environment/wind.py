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

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["WindLoadParams", "harris_spectrum", "norsok_spectrum", "Wind", "make_disturbance",
           "GUST_MODELS"]

GUST_MODELS = ("none", "harris", "norsok", "gauss_markov")


@dataclass(frozen=True, kw_only=True)
class WindLoadParams:
    """Wind-load data of one hull (Fossen 2021, Sec. 10.1.2).

    ``A_F`` [m^2] frontal and ``A_L`` [m^2] lateral projected areas above the waterline, ``L_oa``
    [m] length overall, ``c_x``, ``c_y``, ``c_n`` [-] the small-craft coefficients (Fossen gives
    c_x in 0.50-0.90, c_y in 0.70-0.95, c_n in 0.05-0.20), ``rho_air`` [kg/m^3].
    """

    A_F: float
    A_L: float
    L_oa: float
    c_x: float = 0.70
    c_y: float = 0.80
    c_n: float = 0.10
    rho_air: float = 1.225
    source: str = ""

    def __post_init__(self):
        for name in ("A_F", "A_L", "L_oa", "c_x", "c_y", "c_n", "rho_air"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"wind load parameter {name} = {value!r}: expected a finite number >= 0")

    @classmethod
    def cybership2(cls) -> "WindLoadParams":
        """CyberShip II (L = 1.255 m, B = 0.29 m), areas *estimated* from the hull.

        Assumed freeboard 0.05 m over the whole hull plus a bridge house 0.25 m long, 0.20 m wide,
        0.10 m high (from photographs of the model; no published value found):
        A_F = 0.29 * 0.05 + 0.20 * 0.10 = 0.0345 m^2, A_L = 1.255 * 0.05 + 0.25 * 0.10 = 0.0878 m^2.
        c_x, c_y, c_n are mid-range small-craft values of Fossen 2021, Sec. 10.1.2.
        """
        return cls(A_F=0.0345, A_L=0.0878, L_oa=1.255, c_x=0.70, c_y=0.80, c_n=0.10,
                   source="areas estimated (freeboard 0.05 m + bridge 0.25x0.20x0.10 m); "
                          "coefficients Fossen 2021 Sec. 10.1.2 mid-range")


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

    Parameters: ``speed`` V_bar [m/s], ``direction`` beta_w [rad] (air goes towards), ``gusts`` one
    of :data:`GUST_MODELS`, ``hull`` a :class:`WindLoadParams`, ``n_harmonics`` K,
    ``frequency_band`` (f_min, f_max) [Hz], ``height`` z [m] (NORSOK), ``time_constant`` T_g [s]
    and ``gust_sigma`` sigma_g [m/s] (Gauss-Markov).
    """

    def __init__(self, *, speed, direction, gusts="none", hull=None, n_harmonics=200,
                 frequency_band=(1e-3, 2.0), height=10.0, time_constant=10.0, gust_sigma=None,
                 rng=None):
        if gusts not in GUST_MODELS:
            raise ValueError(f"wind.gusts = {gusts!r}: expected one of {', '.join(GUST_MODELS)}")
        if gusts in ("harris", "norsok") and speed <= 0:
            raise ValueError(f"wind.speed = {speed!r}: the {gusts} spectrum needs a mean speed > 0 m/s")
        self.speed, self.direction, self.gusts = float(speed), float(direction), gusts
        self.hull = hull if hull is not None else WindLoadParams.cybership2()
        self.n_harmonics, self.frequency_band, self.height = int(n_harmonics), frequency_band, height
        self.time_constant = float(time_constant)
        # Default GM intensity: the Harris variance 4 kappa * 1.669 V^2 (sigma ~ 0.13 V_bar).
        self.gust_sigma = 0.132 * self.speed if gust_sigma is None else float(gust_sigma)
        self.amplitude = self.frequency = self.phase = np.zeros(0)
        self._gm = 0.0
        self.reset(rng if rng is not None else np.random.default_rng(0))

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
        h = self.hull
        # q cos(gamma) = rho/2 V_rw u_rw, q sin(gamma) = rho/2 V_rw v_rw, q sin(2 gamma) = rho u_rw v_rw:
        # no trigonometry, and exactly dissipative in still air.
        half_rho = 0.5 * h.rho_air
        speed = np.sqrt(u_rw * u_rw + v_rw * v_rw)
        out = np.empty(eta.shape)
        out[..., 0] = -half_rho * h.c_x * h.A_F * speed * u_rw
        out[..., 1] = -half_rho * h.c_y * h.A_L * speed * v_rw
        out[..., 2] = -h.rho_air * h.c_n * h.A_L * h.L_oa * u_rw * v_rw
        return out


_KEYS = {"kind", "speed", "direction_deg", "gusts", "n_harmonics", "f_min", "f_max", "height",
         "time_constant", "gust_sigma", "A_F", "A_L", "L_oa", "c_x", "c_y", "c_n"}


def _number(spec, key, default, lo=0.0, lo_open=False):
    value = spec.get(key, default)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value <= lo if lo_open else value < lo):
        raise ValueError(f"wind.{key} = {value!r}: expected a finite number {'>' if lo_open else '>='} {lo}")
    return float(value)


def make_disturbance(spec: dict, n: int, rng: np.random.Generator) -> Wind:
    """A :class:`Wind` from ``{kind="wind", speed=5.0, direction_deg=180, gusts="harris"}``.

    Keys: ``speed`` [m/s]; ``direction_deg`` [deg], where the air goes *to* (world, x towards y);
    ``gusts`` in :data:`GUST_MODELS`; ``n_harmonics``; ``f_min``, ``f_max`` [Hz]; ``height`` [m];
    ``time_constant`` [s], ``gust_sigma`` [m/s] (Gauss-Markov); hull overrides ``A_F``, ``A_L``
    [m^2], ``L_oa`` [m], ``c_x``, ``c_y``, ``c_n``. ``n`` is accepted for the common signature.
    """
    if spec.get("kind", "wind") != "wind":
        raise ValueError(f"wind.kind = {spec.get('kind')!r}: expected 'wind'")
    unknown = sorted(set(spec) - _KEYS)
    if unknown:
        raise ValueError(f"wind.{unknown[0]} = {spec[unknown[0]]!r}: unknown key, expected one of "
                         f"{', '.join(sorted(_KEYS))}")
    gusts = spec.get("gusts", "none")
    if gusts not in GUST_MODELS:
        raise ValueError(f"wind.gusts = {gusts!r}: expected one of {', '.join(GUST_MODELS)}")
    speed = _number(spec, "speed", 0.0)
    if gusts in ("harris", "norsok") and speed <= 0:
        raise ValueError(f"wind.speed = {speed!r}: expected > 0 m/s with gusts = {gusts!r}")
    k = spec.get("n_harmonics", 200)
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise ValueError(f"wind.n_harmonics = {k!r}: expected an integer >= 1")
    f_min = _number(spec, "f_min", 1e-3, lo_open=True)
    f_max = _number(spec, "f_max", 2.0, lo=f_min, lo_open=True)
    base = WindLoadParams.cybership2()
    hull = WindLoadParams(**{name: _number(spec, name, getattr(base, name))
                             for name in ("A_F", "A_L", "L_oa", "c_x", "c_y", "c_n")},
                          source=base.source if not {"A_F", "A_L", "L_oa"} & set(spec) else "scenario")
    gust_sigma = spec.get("gust_sigma")
    return Wind(speed=speed, direction=math.radians(_number(spec, "direction_deg", 0.0, lo=-math.inf)),
                gusts=gusts, hull=hull, n_harmonics=k, frequency_band=(f_min, f_max),
                height=_number(spec, "height", 10.0, lo_open=True),
                time_constant=_number(spec, "time_constant", 10.0, lo_open=True),
                gust_sigma=None if gust_sigma is None else _number(spec, "gust_sigma", 0.0), rng=rng)
