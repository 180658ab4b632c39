"""Overlays drawn into the scene: the reference trajectories (static) and each vessel's wake.

Both lie above the water plane at z = 0, the wake above the reference it may coincide with.
Software GL pays ~10 us per user geom, so lines are simplified (Ramer-Douglas-Peucker).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

REFERENCE_RGBA = (0.1, 0.9, 0.3, 0.9)
WAKE_RGBA = (0.95, 0.97, 1.0, 0.9)
_REFERENCE_WIDTH_PX = 2.0
_WAKE_WIDTH_PX = 3.0
_REFERENCE_Z_M = 0.02
_WAKE_Z_M = 0.04
_REFERENCE_TOLERANCE = 1e-3    # RDP tolerance, as a fraction of the reference's bbox diagonal
_MAX_REFERENCE_SEGMENTS = 400  # per reference, after simplification
_MAX_WAKE_SEGMENTS = 30        # per vessel
_IDENTITY_MAT = np.eye(3).ravel()


def _add_line(scn: mujoco.MjvScene, a, b, width: float, rgba) -> None:
    geom = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                        _IDENTITY_MAT, np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width, a, b)
    scn.ngeom += 1


def _simplify(xy: np.ndarray, tol: float) -> np.ndarray:
    """Ramer-Douglas-Peucker: the indices of ``xy`` (N, 2) to keep for a max deviation ``tol``."""
    keep = np.zeros(len(xy), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(xy) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        d = xy[j] - xy[i]
        rel = xy[i + 1:j] - xy[i]
        norm = math.hypot(d[0], d[1])
        dist = (np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / norm if norm > 0
                else np.hypot(rel[:, 0], rel[:, 1]))
        m = int(np.argmax(dist))
        if dist[m] > tol:
            keep[i + 1 + m] = True
            stack += [(i, i + 1 + m), (i + 1 + m, j)]
    return np.flatnonzero(keep)


def _reference_points(xy: np.ndarray, lift: float = 0.0) -> np.ndarray:
    """A reference ``(N, 2)`` as simplified 3-D points ``(M, 3)`` at the overlay height."""
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] < 2:
        raise ValueError(f"a reference must have shape (N, 2), got {xy.shape}")
    xy = xy[np.all(np.isfinite(xy[:, :2]), axis=1), :2]
    if len(xy) >= 2:
        diag = float(np.hypot(*(xy.max(axis=0) - xy.min(axis=0))))
        xy = xy[_simplify(xy, _REFERENCE_TOLERANCE * diag)]
        if len(xy) > _MAX_REFERENCE_SEGMENTS + 1:
            xy = xy[np.linspace(0, len(xy) - 1, _MAX_REFERENCE_SEGMENTS + 1).round().astype(int)]
    return np.column_stack([xy, np.full(len(xy), _REFERENCE_Z_M + lift)])


class Overlays:
    """Reference lines (static) and wakes (moving) as ``mjvScene`` user geoms.

    The references are written once past the model's geoms and kept there: ``mjv_updateScene``
    only rewrites geoms below the count it produces, so when that count is unchanged the
    references are re-enabled by moving ``ngeom`` instead of being rebuilt every frame.
    The wake is sampled at frames that are multiples of a fixed step (plus the current one),
    so its segments do not shimmer from frame to frame.
    """

    def __init__(self, scn: mujoco.MjvScene, references: dict[str, np.ndarray] | None,
                 wake_frames: int, lift: float = 0.0):
        self._scn = scn
        self._lift = float(lift)  # [m] above their flat-sea heights (over a wavy surface's crests)
        self._refs = [_reference_points(xy, self._lift) for xy in (references or {}).values()]
        self._n_ref_geoms = sum(max(len(p) - 1, 0) for p in self._refs)
        self._base: int | None = None
        self._wake_frames = max(int(wake_frames), 0)
        self._wake_step = max(1, math.ceil(self._wake_frames / _MAX_WAKE_SEGMENTS))
        fade = np.linspace(0.0, 1.0, _MAX_WAKE_SEGMENTS + 3)[1:]
        self._wake_rgba = [np.array([*WAKE_RGBA[:3], WAKE_RGBA[3] * f], dtype=np.float32)
                           for f in fade]

    def add(self, track: np.ndarray, k: int) -> None:
        """``track`` (F, n_vessels, 2): vessel xy at every frame; ``k``: the current frame."""
        self._add_references()
        first = max(k - self._wake_frames, 0)
        if self._wake_frames == 0 or k == first:
            return
        step = self._wake_step
        idx = sorted({first, *range(-(-first // step) * step, k, step), k})
        self._add_wakes(track, idx)

    def _add_references(self) -> None:
        scn = self._scn
        if self._base != scn.ngeom:
            self._base = scn.ngeom
            for pts in self._refs:
                for a, b in zip(pts[:-1], pts[1:]):
                    _add_line(scn, a, b, _REFERENCE_WIDTH_PX, REFERENCE_RGBA)
        else:
            scn.ngeom += self._n_ref_geoms

    def _add_wakes(self, track: np.ndarray, idx: list[int]) -> None:
        """Each vessel's track through frames ``idx``, fading towards the oldest."""
        scn = self._scn
        n_seg = len(idx) - 1
        rgba = self._wake_rgba[max(len(self._wake_rgba) - n_seg, 0):]
        a = np.full(3, _WAKE_Z_M + self._lift)
        b = np.full(3, _WAKE_Z_M + self._lift)
        for v in range(track.shape[1]):
            if scn.ngeom + n_seg > scn.maxgeom:
                return
            for s in range(n_seg):
                a[:2] = track[idx[s], v]
                b[:2] = track[idx[s + 1], v]
                _add_line(scn, a, b, _WAKE_WIDTH_PX, rgba[s])
