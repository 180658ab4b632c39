"""Reference trajectories: eta_d(t), eta_d'(t), eta_d''(t) in closed form.

``Reference.sample(t)`` returns shape ``(3, 3)`` (rows eta_d, eta_d', eta_d''; columns x [m],
y [m], psi [rad]) for a scalar t, ``np.shape(t) + (3, 3)`` for an array. Paths whose heading
follows the tangent get psi_d = atan2(y', x') and its derivatives from the position
derivatives up to third order:

    psi' = (x' y'' - y' x'') / v^2,   v^2 = x'^2 + y'^2
    psi'' = (x' y''' - y' x''') / v^2 - 2 psi' (x' x'' + y' y'') / v^2

Every kind registers in :data:`usv_mj.registry.REFERENCES` with its typed spec (what a scenario's
``reference = { kind = "circle", radius = 5.0 }`` table becomes) and its builder ``build(spec)``.
"""
from __future__ import annotations

from typing import Any, Literal

import numpy as np

from usv_mj.registry import REFERENCES
from usv_mj.specs import SpecError, field, spec

__all__ = ["Reference", "PaperTD1", "PaperTD2", "Circle", "Lemniscate", "Line", "Waypoints", "Offset",
           "PaperTD1Spec", "PaperTD2Spec", "CircleSpec", "LemniscateSpec", "LineSpec", "WaypointsSpec",
           "OffsetSpec", "reference_tracks"]


class Reference:
    """A time-parameterised desired pose; subclasses implement :meth:`_sample`."""

    def sample(self, t) -> np.ndarray:
        return self._sample(np.asarray(t, dtype=float))

    def _sample(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError


def _stack(rows):
    """rows: 3 lists of 3 arrays (broadcast) -> ``shape + (3, 3)`` (each written into its slot:
    the values and dtype of nested ``np.stack``, without its broadcast views)."""
    items = [np.asarray(a) for r in rows for a in r]
    out = np.empty(np.broadcast_shapes(*(a.shape for a in items)) + (3, 3), dtype=np.result_type(*items))
    for slot, a in enumerate(items):
        out[..., slot // 3, slot % 3] = a
    return out


def _tangent(p, dp, ddp, dddp):
    """Poses with tangent heading from position derivatives, each ``(..., 2)``."""
    vx, vy = dp[..., 0], dp[..., 1]
    v2 = vx * vx + vy * vy
    cross = vx * ddp[..., 1] - vy * ddp[..., 0]
    psi = np.arctan2(vy, vx)
    r = cross / v2
    r_dot = (vx * dddp[..., 1] - vy * dddp[..., 0]) / v2 - 2.0 * r * (vx * ddp[..., 0] + vy * ddp[..., 1]) / v2
    return _stack([[p[..., 0], p[..., 1], psi], [vx, vy, r], [ddp[..., 0], ddp[..., 1], r_dot]])


class PaperTD1(Reference):
    """T_D1 = [6 sin(0.05 pi t), 2 cos(0.05 pi t), 0.2 t + 2] (paper sec. 4, as printed;
    T_D1(0) = [0, 2, 2] whereas Table 5 gives eta_d(0) = [0, 10, 0], see docs/paper.md)."""

    w = 0.05 * np.pi

    def _sample(self, t):
        w, s, c = self.w, np.sin(self.w * t), np.cos(self.w * t)
        return _stack([[6 * s, 2 * c, 0.2 * t + 2.0], [6 * w * c, -2 * w * s, 0.2],
                       [-6 * w * w * s, -2 * w * w * c, 0.0]])


class PaperTD2(Reference):
    """T_D2 = [sin(0.05 pi t) + 0.15 t, 0.2 t, 0.2 t] (paper sec. 4; T_D2(0) = 0 whereas Table 5
    gives eta_d(0) = [4, 0, 0])."""

    w = 0.05 * np.pi

    def _sample(self, t):
        w, s, c = self.w, np.sin(self.w * t), np.cos(self.w * t)
        return _stack([[s + 0.15 * t, 0.2 * t, 0.2 * t], [w * c + 0.15, 0.2, 0.2], [-w * w * s, 0.0, 0.0]])


class Circle(Reference):
    """Counter-clockwise circle of ``radius`` [m] at ``speed`` [m/s] about ``center`` [m],
    starting at polar angle ``phase`` [rad]; tangent heading (psi_d = theta + pi/2)."""

    def __init__(self, radius=5.0, speed=0.5, center=(0.0, 0.0), phase=0.0):
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"reference.radius = {radius!r}: expected a positive length [m]")
        if not (np.isfinite(speed) and speed != 0):
            raise ValueError(f"reference.speed = {speed!r}: expected a non-zero speed [m/s]")
        self.radius, self.speed, self.phase = float(radius), float(speed), float(phase)
        self.center = np.asarray(center, dtype=float).reshape(2)

    def _sample(self, t):
        a, w = self.radius, self.speed / self.radius
        th = self.phase + w * t
        c, s = np.cos(th), np.sin(th)
        psi = th + np.sign(w) * np.pi / 2
        return _stack([[self.center[0] + a * c, self.center[1] + a * s, psi],
                       [-a * w * s, a * w * c, w], [-a * w * w * c, -a * w * w * s, 0.0]])


class Lemniscate(Reference):
    """Lemniscate of Gerono: x = c_x + a sin(w t), y = c_y + (a/2) sin(2 w t), w = 2 pi/period,
    tangent heading (the speed never vanishes: x' = 0 implies |y'| = a w)."""

    def __init__(self, size=5.0, period=60.0, center=(0.0, 0.0)):
        if not (np.isfinite(size) and size > 0):
            raise ValueError(f"reference.size = {size!r}: expected a positive half-width [m]")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"reference.period = {period!r}: expected a positive period [s]")
        self.a, self.w = float(size), 2 * np.pi / float(period)
        self.center = np.asarray(center, dtype=float).reshape(2)

    def _sample(self, t):
        a, w = self.a, self.w
        s1, c1, s2, c2 = np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)
        p = np.stack([self.center[0] + a * s1, self.center[1] + 0.5 * a * s2], -1)
        dp = np.stack([a * w * c1, a * w * c2], -1)
        ddp = np.stack([-a * w * w * s1, -2 * a * w * w * s2], -1)
        dddp = np.stack([-a * w ** 3 * c1, -4 * a * w ** 3 * c2], -1)
        return _tangent(p, dp, ddp, dddp)


class Line(Reference):
    """Straight line from ``start`` [m] along ``heading`` [rad] at constant ``speed`` [m/s]."""

    def __init__(self, start=(0.0, 0.0), heading=0.0, speed=0.5):
        self.start = np.asarray(start, dtype=float).reshape(2)
        self.heading, self.speed = float(heading), float(speed)
        if not np.isfinite(self.speed):
            raise ValueError(f"reference.speed = {speed!r}: expected a finite speed [m/s]")

    def _sample(self, t):
        c, s, v = np.cos(self.heading), np.sin(self.heading), self.speed
        return _stack([[self.start[0] + v * c * t, self.start[1] + v * s * t, self.heading],
                       [v * c + 0 * t, v * s, 0.0], [0.0 * t, 0.0, 0.0]])


class Waypoints(Reference):
    """Time-stamped waypoints through a C2 cubic spline (scipy ``CubicSpline``).

    ``times`` [s] strictly increasing, ``points`` ``(k, 2)`` [m]; ``bc`` the spline boundary
    condition (``"clamped"``: zero velocity at both ends, ``"natural"``, ``"not-a-knot"``).
    Heading: the path tangent when ``headings`` is None (a clamped spline keeps the tangent
    of the first/last segment where the speed vanishes), else a spline through ``headings``
    [rad]. Outside [times[0], times[-1]] the pose is held (zero velocity).
    """

    def __init__(self, times, points, headings=None, bc="clamped"):
        times = np.asarray(times, dtype=float)
        points = np.asarray(points, dtype=float)
        if times.ndim != 1 or len(times) < 2 or not np.all(np.diff(times) > 0):
            raise ValueError(f"reference.times = {times.tolist()!r}: expected >= 2 strictly increasing times [s]")
        if points.shape != (len(times), 2):
            raise ValueError(f"reference.points: shape {points.shape}, expected ({len(times)}, 2) [m]")
        if bc not in ("clamped", "natural", "not-a-knot"):
            raise ValueError(f"reference.bc = {bc!r}: expected one of clamped, natural, not-a-knot")
        self.times = times
        from scipy.interpolate import CubicSpline  # noqa: PLC0415 - slow import; most runs have no spline
        self.xy = CubicSpline(times, points, bc_type=bc)
        self.psi = None if headings is None else CubicSpline(times, np.unwrap(np.asarray(headings, float)), bc_type=bc)
        eps = 1e-3 * (times[-1] - times[0])
        self._end_psi = [self._tangent_psi(times[0] + eps), self._tangent_psi(times[-1] - eps)]

    def _tangent_psi(self, t):
        d = self.xy(t, 1)
        return float(np.arctan2(d[1], d[0]))

    def _sample(self, t):
        tc = np.clip(t, self.times[0], self.times[-1])
        inside = (t > self.times[0]) & (t < self.times[-1])
        p, dp, ddp, dddp = (self.xy(tc, k) for k in range(4))
        mask = inside[..., None]
        dp, ddp, dddp = dp * mask, ddp * mask, dddp * mask
        if self.psi is not None:
            psi = [self.psi(tc), self.psi(tc, 1) * inside, self.psi(tc, 2) * inside]
            return _stack([[p[..., 0], p[..., 1], psi[0]], [dp[..., 0], dp[..., 1], psi[1]],
                           [ddp[..., 0], ddp[..., 1], psi[2]]])
        v2 = (dp ** 2).sum(-1)
        moving = v2 > 1e-12
        safe = np.where(moving[..., None], dp, [1.0, 0.0])
        out = _tangent(p, safe, ddp, dddp)
        fallback = np.where(t <= 0.5 * (self.times[0] + self.times[-1]), *self._end_psi)
        out[..., 0, 2] = np.where(moving, out[..., 0, 2], fallback)
        out[..., 1, :] = np.where(moving[..., None], out[..., 1, :], np.concatenate([dp, 0 * dp[..., :1]], -1))
        out[..., 2, 2] = np.where(moving, out[..., 2, 2], 0.0)
        return out


class Offset(Reference):
    """A formation slot: ``reference`` shifted by ``offset_xy`` [m] in the ``"world"`` frame or
    in the reference's ``"heading"`` frame (p = p_ref + R(psi_d) o, so
    p' = p_ref' + psi_d' S R o and p'' = p_ref'' + (psi_d'' S - psi_d'^2 I) R o)."""

    def __init__(self, reference: Reference, offset_xy, frame="world"):
        if frame not in ("world", "heading"):
            raise ValueError(f"reference.frame = {frame!r}: expected 'world' or 'heading'")
        self.reference, self.frame = reference, frame
        self.offset = np.asarray(offset_xy, dtype=float).reshape(2)

    def _sample(self, t):
        out = np.array(self.reference.sample(t), dtype=float)
        if self.frame == "world":
            out[..., 0, :2] += self.offset
            return out
        psi, r, r_dot = out[..., 0, 2], out[..., 1, 2], out[..., 2, 2]
        c, s = np.cos(psi), np.sin(psi)
        ro = np.stack([c * self.offset[0] - s * self.offset[1], s * self.offset[0] + c * self.offset[1]], -1)
        sro = np.stack([-ro[..., 1], ro[..., 0]], -1)  # S R o, S = [[0, -1], [1, 0]]
        out[..., 0, :2] += ro
        out[..., 1, :2] += r[..., None] * sro
        out[..., 2, :2] += r_dot[..., None] * sro - (r * r)[..., None] * ro
        return out


# --- specs: one registered kind per reference ---------------------------------------------------

_CENTER = "centre [x, y] of the path, world frame"


@REFERENCES.register("paper_td1", build=lambda s: PaperTD1())
@spec
class PaperTD1Spec:
    """The paper's T_D1 (sec. 4, as printed; :class:`PaperTD1`): no parameters."""


@REFERENCES.register("paper_td2", build=lambda s: PaperTD2())
@spec
class PaperTD2Spec:
    """The paper's T_D2 (sec. 4, as printed; :class:`PaperTD2`): no parameters."""


@REFERENCES.register("circle", build=lambda s: Circle(radius=s.radius, speed=s.speed, center=s.center,
                                                      phase=s.phase))
@spec
class CircleSpec:
    """A circle at constant speed with tangent heading (:class:`Circle`)."""

    radius: float = field(5.0, unit="m", gt=0, doc="radius of the circle")
    speed: float = field(0.5, unit="m/s", doc="speed along the circle, non-zero: > 0 counter-clockwise, < 0 clockwise")
    center: tuple[float, float] = field((0.0, 0.0), unit="m", doc=_CENTER)
    phase: float = field(0.0, unit="rad", doc="polar angle of the start point about the centre")

    def check(self) -> None:
        if self.speed == 0:
            raise SpecError("speed", self.speed, "expected a non-zero number (m/s)")


@REFERENCES.register("lemniscate", build=lambda s: Lemniscate(size=s.size, period=s.period, center=s.center))
@spec
class LemniscateSpec:
    """A lemniscate of Gerono with tangent heading (:class:`Lemniscate`)."""

    size: float = field(5.0, unit="m", gt=0, doc="half-width a: x = c_x + a sin(w t), y = c_y + (a/2) sin(2 w t)")
    period: float = field(60.0, unit="s", gt=0, doc="time of one figure eight, w = 2 pi / period")
    center: tuple[float, float] = field((0.0, 0.0), unit="m", doc=_CENTER)


@REFERENCES.register("line", build=lambda s: Line(start=s.start, heading=s.heading, speed=s.speed))
@spec
class LineSpec:
    """A straight line at constant speed and heading (:class:`Line`)."""

    start: tuple[float, float] = field((0.0, 0.0), unit="m", doc="position [x, y] at t = 0, world frame")
    heading: float = field(0.0, unit="rad", doc="direction of travel and desired heading psi_d (0 = +x)")
    speed: float = field(0.5, unit="m/s", doc="speed along the heading (0 holds the start pose)")


@REFERENCES.register("waypoints", build=lambda s: Waypoints(s.times, s.points, s.headings, s.bc))
@spec
class WaypointsSpec:
    """Time-stamped waypoints through a C2 cubic spline (:class:`Waypoints`)."""

    times: tuple[float, ...] = field(unit="s", min_len=2, doc="time of each waypoint, strictly increasing")
    points: tuple[tuple[float, float], ...] = field(unit="m", min_len=2, doc="[x, y] of each waypoint, world frame")
    headings: tuple[float, ...] | None = field(None, unit="rad", doc="psi_d at each waypoint (default: the tangent)")
    bc: Literal["clamped", "natural", "not-a-knot"] = field(
        "clamped", doc="spline boundary condition (clamped: zero velocity at both ends)")

    def check(self) -> None:
        if not all(b > a for a, b in zip(self.times, self.times[1:])):
            raise SpecError("times", self.times, "expected strictly increasing times (s)")
        if len(self.points) != len(self.times):
            raise SpecError("points", self.points, f"expected {len(self.times)} [x, y] points, one per time")
        if self.headings is not None and len(self.headings) != len(self.times):
            raise SpecError("headings", self.headings, f"expected {len(self.times)} headings, one per time")


@REFERENCES.register("offset", build=lambda s: Offset(REFERENCES.build(s.reference), s.offset, s.frame))
@spec
class OffsetSpec:
    """Another reference shifted by a constant offset (:class:`Offset`): a formation slot."""

    reference: Any = field(family="references", doc="the reference shifted (a table with its own kind)")
    offset: tuple[float, float] = field(unit="m", doc="world [dx, dy], or [ahead, port] in the heading frame")
    frame: Literal["world", "heading"] = field("world", doc="frame of the offset: world, or the reference's heading")

    def check(self) -> None:
        kind = getattr(self.reference, "kind", None)
        if not (isinstance(kind, str) and kind in REFERENCES.names()
                and isinstance(self.reference, REFERENCES.get(kind).spec)):
            raise SpecError("reference", self.reference,
                            f"expected a reference spec (one of {', '.join(REFERENCES.names())})")


# --- scene tracks ---------------------------------------------------------------------------------

def reference_tracks(references, names, duration: float, samples: int = 400) -> dict[str, np.ndarray]:
    """Each vessel's desired track, ``name -> (samples, 2)`` world [x, y] [m] at ``samples`` times
    evenly over [0, duration] s, for the scene drawn in a log.

    ``references``: the simulation's (reference, vessel indices) pairs, each reference sampled once,
    vectorized in t (``sample(t)`` of shape ``(samples, 3, 3)``, or ``(samples, k, 3, 3)`` for k
    vessels); ``names``: the vessels' names by index. A reference that is not ``precomputable`` (a
    formation slot following its measured leader, known only as the run goes) is left out.
    """
    t = np.linspace(0.0, float(duration), int(samples))
    tracks = {}
    for reference, index in references:
        if not getattr(reference, "precomputable", True):
            continue
        index = np.atleast_1d(index)
        poses = np.asarray(reference.sample(t), dtype=float).reshape(len(t), len(index), 3, 3)
        for column, i in enumerate(index):
            tracks[names[i]] = poses[:, column, 0, :2].copy()
    return tracks
