"""Line-of-sight path following (Fossen 2021, ch. 12.4): LOS, integral LOS and adaptive LOS.

A path is a polyline of straight segments (waypoints) or a densely sampled cubic spline through
them. On the active segment k (from p_k, path-tangential angle pi_p), the along-track and
cross-track errors of a position p = [x, y] are (Fossen 2021, eq. 12.55)

    x_e =  (x - x_k) cos(pi_p) + (y - y_k) sin(pi_p)
    y_e = -(x - x_k) sin(pi_p) + (y - y_k) cos(pi_p)

so y_e > 0 when the vessel is to the left (port side) of the path, world frame z up. The
desired heading, lookahead distance Delta [m] (Fossen 2021, eqs. 12.79, 12.108, 12.111):

    LOS    psi_d = pi_p - atan(y_e / Delta)
    ILOS   psi_d = pi_p - atan((y_e + kappa y_int) / Delta),
           y_int' = Delta y_e / (Delta^2 + (y_e + kappa y_int)^2)
    ALOS   psi_d = pi_p - beta_hat - atan(y_e / Delta),
           beta_hat' = gamma Delta y_e / sqrt(Delta^2 + y_e^2)

Plain LOS steers the heading, not the course: a crab angle beta (current, wind) leaves a steady
y_e = -Delta tan(beta); ILOS and ALOS integrate it away. Each guidance law is a reference kind
whose object is not precomputable: the simulation calls ``observe(t, eta, nu, tau, delta_hat)``
every control period, and ``sample(t)`` returns rows [x_p, y_p, psi_d], [U_d cos psi_d,
U_d sin psi_d, 0], 0: the vessel's projection on the active leg (so a logged position error is
the cross-track error) and the desired speed along psi_d.
``internals`` holds ``cross_track``, ``along_track`` (from the path's start) and ``los_state``.
"""
from __future__ import annotations

import copy
from typing import Literal

import numpy as np

from usv_mj.registry import REFERENCES
from usv_mj.specs import SpecError, field, spec

__all__ = ["Path", "polyline", "spline_path", "path_errors", "LOSGuidance", "LOSSpec", "ILOSSpec", "ALOSSpec"]

_SPLINE_SAMPLES = 400  # points of a spline path's polyline (chord error << 1 mm on harbour-sized paths)


class Path:
    """A polyline ``points`` (k, 2) [m], k >= 2, no zero-length segment."""

    def __init__(self, points):
        p = np.asarray(points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
            raise ValueError(f"path points: shape {p.shape}, expected (k >= 2, 2) [m]")
        d = np.diff(p, axis=0)
        length = np.hypot(d[:, 0], d[:, 1])
        if np.any(length <= 1e-9):
            raise ValueError("path points: two consecutive points coincide")
        self.points, self.length = p, length
        self.angle = np.arctan2(d[:, 1], d[:, 0])            # pi_p of each segment
        self.start = np.concatenate([[0.0], np.cumsum(length)])  # arc length at each point

    def offset(self, lateral: float) -> "Path":
        """The path shifted ``lateral`` [m] to its left (mitred corners)."""
        if lateral == 0:
            return self
        normals = np.stack([-np.sin(self.angle), np.cos(self.angle)], -1)
        vertex = np.concatenate([normals[:1], normals[:-1] + normals[1:], normals[-1:]])
        scale = np.concatenate([[1.0], 1.0 + np.sum(normals[:-1] * normals[1:], -1), [1.0]])
        vertex = vertex / scale[:, None]  # mitre: (n_k + n_k+1) / (1 + n_k . n_k+1), length 1/cos(turn/2)
        return Path(self.points + lateral * vertex)


def polyline(points) -> Path:
    """Straight segments through the waypoints."""
    return Path(points)


def spline_path(points, samples: int = _SPLINE_SAMPLES) -> Path:
    """A C2 cubic spline through the waypoints, parameterised by chord length, as a dense polyline."""
    from scipy.interpolate import CubicSpline  # noqa: PLC0415 - ~0.2 s to import; most runs have no spline path

    p = np.asarray(points, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    return Path(CubicSpline(s, p, bc_type="natural")(np.linspace(0.0, s[-1], samples)))


def path_errors(path: Path, segment: int, xy) -> tuple[float, float]:
    """(x_e, y_e) [m] of the position ``xy`` on ``segment`` (module docstring, eq. 12.55)."""
    dx, dy = xy[0] - path.points[segment, 0], xy[1] - path.points[segment, 1]
    c, s = np.cos(path.angle[segment]), np.sin(path.angle[segment])
    return dx * c + dy * s, -dx * s + dy * c


class LOSGuidance:
    """LOS, ILOS or ALOS guidance along ``path`` (module docstring) for vessel ``index`` of the fleet.

    ``lookahead`` Delta [m]; ``speed`` U_d [m/s]; ``method`` "los" | "ilos" | "alos"; ``gain``
    kappa (ILOS, -) or gamma (ALOS, 1/(m s)); ``acceptance`` [m]: the next segment becomes
    active when the along-track distance left on this one is below it (Fossen 2021, eq. 12.60).
    """

    precomputable = False

    def __init__(self, path: Path, *, lookahead: float, speed: float, method: str = "los", gain: float = 0.0,
                 acceptance: float = 0.0, index: int = 0):
        if method not in ("los", "ilos", "alos"):
            raise ValueError(f"LOS method = {method!r}: expected los, ilos or alos")
        self.path, self.lookahead, self.speed = path, float(lookahead), float(speed)
        self.method, self.gain, self.acceptance, self.index = method, float(gain), float(acceptance), int(index)
        self.internals = {"cross_track": np.zeros(1), "along_track": np.zeros(1), "los_state": np.zeros(1)}
        self.reset()

    def bind(self, index: int) -> "LOSGuidance":
        """A copy guiding vessel ``index`` of the fleet (the composition root binds each vessel's own)."""
        other = copy.copy(self)
        other.index = int(index)
        other.internals = {k: np.zeros(1) for k in self.internals}
        other.reset()
        return other

    def reset(self) -> None:
        self.segment, self.state, self.t = 0, 0.0, None
        self.psi_d = float(self.path.angle[0])
        self.target = self.path.points[0].copy()
        for value in self.internals.values():
            value[:] = 0.0

    def _advance(self, xy) -> tuple[float, float]:
        path = self.path
        x_e, y_e = path_errors(path, self.segment, xy)
        while self.segment < len(path.length) - 1 and x_e >= path.length[self.segment] - self.acceptance:
            self.segment += 1
            x_e, y_e = path_errors(path, self.segment, xy)
        return x_e, y_e

    def heading(self, y_e: float) -> float:
        """psi_d [rad] for the cross-track error ``y_e`` [m] and the present LOS state."""
        pi_p, delta = self.path.angle[self.segment], self.lookahead
        if self.method == "ilos":
            return pi_p - np.arctan((y_e + self.gain * self.state) / delta)
        if self.method == "alos":
            return pi_p - self.state - np.arctan(y_e / delta)
        return pi_p - np.arctan(y_e / delta)

    def _state_rate(self, y_e: float) -> float:
        delta = self.lookahead
        if self.method == "ilos":
            return delta * y_e / (delta * delta + (y_e + self.gain * self.state) ** 2)
        if self.method == "alos":
            return self.gain * delta * y_e / np.sqrt(delta * delta + y_e * y_e)
        return 0.0

    def observe(self, t, eta, nu, tau=None, delta_hat=None) -> None:
        """Take this vessel's row of the fleet's measured ``eta`` (n, 3); advance the LOS state
        (forward Euler over the time since the last call)."""
        xy = np.asarray(eta, dtype=float)[self.index, :2]
        x_e, y_e = self._advance(xy)
        if self.t is not None and t > self.t:
            self.state += (t - self.t) * self._state_rate(y_e)
        self.t = float(t)
        self.psi_d = float(self.heading(y_e))
        pi_p = self.path.angle[self.segment]
        along = np.array([np.cos(pi_p), np.sin(pi_p)])
        self.target = self.path.points[self.segment] + x_e * along
        self.internals["cross_track"][0] = y_e
        self.internals["along_track"][0] = self.path.start[self.segment] + x_e
        self.internals["los_state"][0] = self.state

    def sample(self, t) -> np.ndarray:
        c, s = np.cos(self.psi_d), np.sin(self.psi_d)
        row = np.array([[self.target[0], self.target[1], self.psi_d], [self.speed * c, self.speed * s, 0.0],
                        [0.0, 0.0, 0.0]])
        return np.broadcast_to(row, np.shape(t) + (3, 3)).copy()


# --- specs ----------------------------------------------------------------------------------------

def _build(method):
    def build(s):
        path = (spline_path if s.path == "spline" else polyline)(s.waypoints).offset(s.offset)
        return LOSGuidance(path, lookahead=s.lookahead, speed=s.speed, method=method,
                           gain=getattr(s, "gain", 0.0), acceptance=s.acceptance)
    return build


@spec
class _PathSpec:
    waypoints: tuple[tuple[float, float], ...] = field(unit="m", min_len=2, doc="[x, y] of each waypoint, world frame")
    path: Literal["straight", "spline"] = field("straight", doc="straight segments, or a cubic spline through them")
    offset: float = field(0.0, unit="m", doc="lateral shift of the path to its left (formation lanes)")
    lookahead: float = field(2.0, unit="m", gt=0, doc="lookahead distance Delta")
    speed: float = field(0.3, unit="m/s", ge=0, doc="desired surge speed U_d")
    acceptance: float = field(0.0, unit="m", ge=0, doc="switch segment this far before its end")

    def check(self) -> None:
        pts = np.asarray(self.waypoints, dtype=float)
        if np.any(np.hypot(*np.diff(pts, axis=0).T) <= 1e-9):
            raise SpecError("waypoints", self.waypoints, "expected no two consecutive equal waypoints")


@REFERENCES.register("los", build=_build("los"))
@spec
class LOSSpec(_PathSpec):
    """Line-of-sight guidance with a lookahead distance (Fossen 2021, eq. 12.79; :mod:`usv_mj.los`)."""


@REFERENCES.register("ilos", build=_build("ilos"))
@spec
class ILOSSpec(_PathSpec):
    """Integral LOS: removes the crab angle of current and wind (Fossen 2021, eq. 12.108)."""

    gain: float = field(0.05, unit="-", gt=0, doc="integral gain kappa")


@REFERENCES.register("alos", build=_build("alos"))
@spec
class ALOSSpec(_PathSpec):
    """Adaptive LOS: estimates the crab angle beta_hat (Fossen 2021, eq. 12.111)."""

    gain: float = field(0.005, unit="1/(m s)", gt=0, doc="adaptation gain gamma")
