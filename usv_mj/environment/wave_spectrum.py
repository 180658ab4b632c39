"""The sea state: wave spectra, directional spreading and the seeded sampling of components.

Sea state (deep water, omega^2 = g k; the NTNU basin is 1.5 m deep, k h > pi for T < 1.4 s): a sum
of components (a_j, omega_j, theta_j, phi_j) whose elevation and loads :mod:`usv_mj.environment.waves`
computes; ``theta`` is the direction a component travels *towards* (world, x towards y).

Spectra (DNV-RP-C205, Sec. 3.5.5; Fossen 2021, Sec. 10.2.1), omega [rad/s]:

    S_PM(omega) = 5/16 H_s^2 omega_p^4 omega^-5 exp(-5/4 (omega_p/omega)^4)
    S_J(omega)  = S_PM(omega) gamma^exp(-(omega - omega_p)^2 / (2 sigma^2 omega_p^2)),
                  sigma = 0.07 (omega <= omega_p), 0.09 (omega > omega_p)

each normalised numerically so that 4 sqrt(m0) = H_s exactly (DNV's A_gamma = 1 - 0.287 ln gamma
is good to ~1 %). Spreading D(theta - theta_0): ``"cos2s"`` C(s) cos^(2s)((theta - theta_0)/2)
on (-pi, pi], ``"cos2"`` 2/pi cos^2(theta - theta_0) on |theta - theta_0| < pi/2, or ``"none"``.

Sampling (seeded), ``sampling`` one of :data:`SAMPLINGS`; both cut the band [0.5, 6] omega_p (it holds
> 99.9 % of m0: the PM tail above 6 omega_p is 5/4 6^-4 = 1e-3 of m0, below 0.5 omega_p e^-20) into N_omega
frequency bins and the spreading into N_theta sectors of equal weight; every one of the N_omega N_theta
components gets its own frequency drawn uniformly inside its bin and its own direction drawn inside its
sector (stratified), and a uniform random phase. Distinct frequencies make the record non-periodic and
make its variance converge to the band's m0 (no two directions lock at one frequency).

* ``"equal_energy"`` (the default): bins of equal energy, every amplitude a = sqrt(2 m0 / (N_omega N_theta)).
  Few components resolve the peak well; the sparse tail components each carry a whole band's energy, so a
  hull whose transfer function is large in the tail (a small hull in a long sea) over-responds there.
* ``"equal_spacing"``: bins of equal width d omega = 5.5 omega_p / N_omega (the standard choice for response
  statistics; Faltinsen 1990, Sec. 2.3), a = sqrt(2 S_bin d omega / N_theta) with S_bin d omega the
  spectrum's integral over the bin (so the components' variance sums to the band's m0 exactly). Equally
  spaced frequencies repeat every 2 pi / d omega = 2 pi N_omega / (5.5 omega_p) (e.g. 400 s for
  N_omega = 250, T_p = 8.8 s); the random offset inside each bin breaks the exact repetition, but the
  record resolves the spectrum no finer than d omega: a run longer than 2 pi / d omega adds no new
  frequencies.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["WaveSpectrum", "SPREADINGS", "SAMPLINGS", "G", "sample_components"]

G = 9.81  # [m/s^2]
SPREADINGS = ("none", "cos2", "cos2s")
SAMPLINGS = ("equal_energy", "equal_spacing")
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


def sample_components(spectrum: WaveSpectrum, direction: float, spreading: str, s: float,
                      n_frequencies: int, n_directions: int, rng: np.random.Generator,
                      sampling: str = "equal_energy"):
    """(omega [rad/s], theta [rad], phase [rad], amplitude [m]), each (N_omega N_theta,), drawn from ``rng``."""
    if sampling not in SAMPLINGS:
        raise ValueError(f"waves.sampling = {sampling!r}: expected one of {', '.join(SAMPLINGS)}")
    nw, nd = n_frequencies, n_directions
    wp = spectrum.omega_p
    w = np.linspace(_BAND[0] * wp, _BAND[1] * wp, _GRID)
    dens = spectrum.density(w)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(w))])
    m0 = cdf[-1]
    if sampling == "equal_energy":
        edges = np.interp(np.linspace(0.0, 1.0, nw + 1), cdf / m0, w)
        amplitude = np.full(nw * nd, math.sqrt(2.0 * m0 / (nw * nd)))
    else:
        edges = np.linspace(_BAND[0] * wp, _BAND[1] * wp, nw + 1)
        energy = np.diff(_bin_integrals(spectrum, edges))                  # int_bin S d omega, (nw,)
        amplitude = np.repeat(np.sqrt(2.0 * energy / nd), nd)
    omega = rng.uniform(edges[:-1, None], edges[1:, None], (nw, nd))
    if spreading == "none":
        theta = np.full((nw, nd), direction)
    else:
        grid, dcdf = _spreading_cdf(spreading, s)
        u = (np.arange(nd) + rng.uniform(size=(nw, nd))) / nd
        theta = direction + np.interp(u, dcdf, grid)
    phase = rng.uniform(0.0, 2.0 * np.pi, (nw, nd))
    return omega.ravel(), theta.ravel(), phase.ravel(), amplitude


def _bin_integrals(spectrum: WaveSpectrum, edges: np.ndarray) -> np.ndarray:
    """int_{edges[0]}^{edges[i]} S d omega at every edge (trapezoids, >= 64 points per bin, >= _GRID in all)."""
    per = max(64, -(-(_GRID - 1) // (edges.size - 1)))
    w = np.concatenate([np.linspace(a, b, per + 1)[:-1] for a, b in zip(edges[:-1], edges[1:])] + [edges[-1:]])
    dens = spectrum.density(w)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(w))])
    return cdf[::per]
