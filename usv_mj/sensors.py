"""Sensors: GNSS position, compass heading, velocity and gyro rate, with noise, bias and latency.

For each vessel, at every call ``measure(t, eta, nu)`` (the simulator calls it at its control rate):

    eta_meas = eta(t - tau_d) + b_eta(t) + w_eta,   nu_meas = nu(t - tau_d) + [0, 0, b_r(t)] + w_nu

* white noise w ~ N(0, sigma^2): GNSS ``gnss_sigma`` [m] on x, y; compass ``compass_sigma`` [rad]
  on psi; ``velocity_sigma`` [m/s] on u, v (GNSS/DVL velocity resolved in the body frame);
  gyro ``gyro_sigma`` [rad/s] on r;
* biases as random walks b' = sigma_b w (the usual driven-bias sensor model), discretized exactly,
  b_{k+1} = b_k + sigma_b sqrt(t_{k+1} - t_k) xi: ``gnss_bias_rw`` [m/sqrt(s)],
  ``compass_bias_rw`` [rad/sqrt(s)], ``gyro_bias_rw`` [rad/s/sqrt(s)]; zero at reset;
* latency tau_d [s]: true samples are kept in a preallocated ring buffer of ``buffer`` entries and the
  newest one at least ``latency`` old is returned (the oldest one until the buffer reaches back far
  enough), so the delay is quantised to the call period.

Heading is returned continuous (like the truth) unless ``wrap_heading`` is set (then in (-pi, pi]).
Every random number comes from the ``np.random.Generator`` given at reset, a fixed 10 normals per
vessel per call, so a run is reproducible bit for bit whatever sigmas are zero.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usv_mj.registry import SENSORS
from usv_mj.specs import field, spec

__all__ = ["SensorParams", "Sensors", "NavigationSensorsSpec", "MAX_BUFFER", "DEFAULT_KIND"]

DEFAULT_KIND = "navigation"  # the kind of a scenario's ``sensors`` table, which names none
MAX_BUFFER = 100_000  # ring-buffer entries per vessel (each holds 6 floats; scanned at every call)


@dataclass(frozen=True, kw_only=True)
class SensorParams:
    """Noise, bias and latency of the navigation sensors (units in the module docstring)."""

    gnss_sigma: float = 0.0
    gnss_bias_rw: float = 0.0
    compass_sigma: float = 0.0
    compass_bias_rw: float = 0.0
    velocity_sigma: float = 0.0
    gyro_sigma: float = 0.0
    gyro_bias_rw: float = 0.0
    latency: float = 0.0
    buffer: int = 256
    wrap_heading: bool = False

    def __post_init__(self):
        for name in ("gnss_sigma", "gnss_bias_rw", "compass_sigma", "compass_bias_rw", "velocity_sigma",
                     "gyro_sigma", "gyro_bias_rw", "latency"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0):
                raise ValueError(f"sensors.{name} = {value!r}: expected a finite number >= 0")
        if not isinstance(self.buffer, int) or self.buffer < 2:
            raise ValueError(f"sensors.buffer = {self.buffer!r}: expected an integer >= 2")

    @property
    def white(self) -> np.ndarray:
        """sigma of [x, y, psi, u, v, r] white noise."""
        return np.array([self.gnss_sigma, self.gnss_sigma, self.compass_sigma,
                         self.velocity_sigma, self.velocity_sigma, self.gyro_sigma])

    @property
    def walk(self) -> np.ndarray:
        """sigma_b of the [x, y, psi, r] bias random walks."""
        return np.array([self.gnss_bias_rw, self.gnss_bias_rw, self.compass_bias_rw, self.gyro_bias_rw])


class Sensors:
    """Seeded sensor suite for n vessels; ``measure(t, eta, nu) -> (eta_meas, nu_meas)``."""

    def __init__(self, params: SensorParams, n: int = 1, rng: np.random.Generator | None = None):
        self.params = params
        self.n = int(n)
        self._white = params.white
        self._walk = params.walk
        self.reset(rng if rng is not None else np.random.default_rng(0))

    def reset(self, rng: np.random.Generator, n: int | None = None) -> None:
        """Empty the delay buffer, zero the biases, and take ``rng`` for all later draws."""
        self._rng = rng
        self.n = self.n if n is None else int(n)
        cap = self.params.buffer
        self._times = np.full(cap, -np.inf)
        self._samples = np.zeros((cap, self.n, 6))
        self._head = -1
        self._t_last = None
        self.bias = np.zeros((self.n, 4))   # [x, y, psi, r]

    def _delayed(self, t) -> np.ndarray:
        due = self._times <= t - self.params.latency + 1e-12
        if due.any():
            idx = np.argmax(np.where(due, self._times, -np.inf))
        else:
            idx = np.argmin(np.where(np.isfinite(self._times), self._times, np.inf))
        return self._samples[idx]

    def measure(self, t: float, eta, nu):
        """Record the truth at ``t`` [s] and return the (delayed, biased, noisy) measurement.

        ``eta`` and ``nu`` are (n, 3); returns ``eta_meas`` and ``nu_meas``, both (n, 3).
        """
        self._head = (self._head + 1) % self.params.buffer
        self._times[self._head] = t
        self._samples[self._head, :, :3] = eta
        self._samples[self._head, :, 3:] = nu
        xi = self._rng.standard_normal((self.n, 10))
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        self._t_last = t
        self.bias += self._walk * math.sqrt(dt) * xi[:, 6:]
        out = self._delayed(t) + self._white * xi[:, :6]
        out[:, :3] += self.bias[:, :3]
        out[:, 5] += self.bias[:, 3]
        if self.params.wrap_heading:
            out[:, 2] = np.pi - np.mod(np.pi - out[:, 2], 2.0 * np.pi)
        return out[:, :3], out[:, 3:]


# -- the "navigation" kind (the default of a ``sensors`` table) ----------------------------------
_DEG = math.pi / 180


def _build(s: "NavigationSensorsSpec", *, n, rng) -> Sensors:
    params = SensorParams(
        gnss_sigma=s.gnss_sigma, gnss_bias_rw=s.gnss_bias_rw, compass_sigma=s.compass_sigma_deg * _DEG,
        compass_bias_rw=s.compass_bias_rw_deg * _DEG, velocity_sigma=s.velocity_sigma, gyro_sigma=s.gyro_sigma,
        gyro_bias_rw=s.gyro_bias_rw, latency=s.latency, buffer=s.buffer, wrap_heading=s.wrap_heading)
    return Sensors(params, n, rng)


@SENSORS.register(DEFAULT_KIND, build=_build)
@spec
class NavigationSensorsSpec:
    """GNSS, compass, velocity and gyro with white noise, random-walk biases and a latency.

    All zero (the defaults): perfect sensors, the truth passed through.
    """

    gnss_sigma: float = field(0.0, unit="m", ge=0, doc="GNSS white-noise std on x, y")
    gnss_bias_rw: float = field(0.0, unit="m/sqrt(s)", ge=0, doc="GNSS bias random-walk intensity")
    compass_sigma_deg: float = field(0.0, unit="deg", ge=0, doc="compass white-noise std on psi")
    compass_bias_rw_deg: float = field(0.0, unit="deg/sqrt(s)", ge=0, doc="compass bias random-walk intensity")
    velocity_sigma: float = field(0.0, unit="m/s", ge=0, doc="velocity white-noise std on u, v")
    gyro_sigma: float = field(0.0, unit="rad/s", ge=0, doc="gyro white-noise std on r")
    gyro_bias_rw: float = field(0.0, unit="rad/s/sqrt(s)", ge=0, doc="gyro bias random-walk intensity")
    latency: float = field(0.0, unit="s", ge=0, doc="delay tau_d of every measurement (quantised to the call period)")
    buffer: int = field(256, ge=2, le=MAX_BUFFER,
                        doc="ring-buffer entries kept for the latency (>= latency / control period + 1)")
    wrap_heading: bool = field(False, doc="return psi in (-pi, pi] instead of continuous")
