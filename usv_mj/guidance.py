"""Reference trajectories: eta_d(t), eta_d'(t), eta_d''(t) in closed form.

``Reference.sample(t)`` returns shape ``(3, 3)`` (rows eta_d, eta_d', eta_d''; columns x [m],
y [m], psi [rad]) for a scalar t, ``np.shape(t) + (3, 3)`` for an array. Paths whose heading
follows the tangent get psi_d = atan2(y', x') and its derivatives from the position
derivatives up to third order:

    psi' = (x' y'' - y' x'') / v^2,   v^2 = x'^2 + y'^2
    psi'' = (x' y''' - y' x''') / v^2 - 2 psi' (x' x'' + y' y'') / v^2
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

__all__ = ["Reference", "PaperTD1", "PaperTD2", "Circle", "Lemniscate", "Line", "Waypoints",
           "Offset", "make_reference", "REFERENCE_KINDS"]


class Reference:
    """A time-parameterised desired pose; subclasses implement :meth:`_sample`."""

    def sample(self, t) -> np.ndarray:
        return self._sample(np.asarray(t, dtype=float))

    def _sample(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError


def _stack(rows):
    """rows: 3 lists of 3 arrays (broadcast) -> ``shape + (3, 3)``."""
    rows = [np.broadcast_arrays(*r) for r in rows]
    shape = np.broadcast_shapes(*(a.shape for r in rows for a in r))
    return np.stack([np.stack([np.broadcast_to(a, shape) for a in r], -1) for r in rows], -2)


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


def _build(kind, cls, spec, keys, where):
    unknown = sorted(set(spec) - set(keys) - {"kind"})
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: unknown key for kind {kind!r}; expected one of "
                         f"{', '.join(keys) or '(none)'}")
    return cls(**{k: spec[k] for k in keys if k in spec})


_KINDS = {
    "paper_td1": (PaperTD1, ()),
    "paper_td2": (PaperTD2, ()),
    "circle": (Circle, ("radius", "speed", "center", "phase")),
    "lemniscate": (Lemniscate, ("size", "period", "center")),
    "line": (Line, ("start", "heading", "speed")),
    "waypoints": (Waypoints, ("times", "points", "headings", "bc")),
}
REFERENCE_KINDS = (*_KINDS, "offset")


def make_reference(spec: dict, *, where="reference") -> Reference:
    """A reference from a spec: ``{"kind": "paper_td2"}``, ``{"kind": "circle", "radius": 5.0,
    "speed": 0.5, "center": [0, 0]}``, ``{"kind": "waypoints", "times": [...], "points": [...]}``,
    ``{"kind": "offset", "reference": {...}, "offset": [dx, dy], "frame": "heading"}``."""
    if not isinstance(spec, dict):
        raise ValueError(f"{where}: {spec!r}, expected a table with a 'kind'")
    kind = spec.get("kind")
    if kind not in REFERENCE_KINDS:
        raise ValueError(f"{where}.kind: {kind!r}, expected one of {', '.join(REFERENCE_KINDS)}")
    if kind == "offset":
        unknown = sorted(set(spec) - {"kind", "reference", "offset", "frame"})
        if unknown:
            raise ValueError(f"{where}.{unknown[0]}: unknown key for kind 'offset'; expected reference, offset, frame")
        if "reference" not in spec or "offset" not in spec:
            raise ValueError(f"{where}: kind 'offset' needs 'reference' and 'offset'")
        return Offset(make_reference(spec["reference"], where=f"{where}.reference"), spec["offset"],
                      spec.get("frame", "world"))
    cls, keys = _KINDS[kind]
    return _build(kind, cls, spec, keys, where)
