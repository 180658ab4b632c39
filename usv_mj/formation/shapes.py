"""Named formation shapes: the followers' slots in the formation frame (x ahead, y to port, the
leader at the origin), ``spacing`` the smallest distance between any two slots, the leader's included."""
from __future__ import annotations

import numpy as np

__all__ = ["SHAPES", "shape_offsets", "rotate"]

SHAPES = ("triangle", "line_abreast", "column", "v", "diamond", "grid", "custom")
_C45 = np.sqrt(0.5)


def _lattice(cells: np.ndarray, n: int) -> np.ndarray:
    """The first n cells (k, 2) after the leader's (row 0): nearest first, port before starboard."""
    cells = cells[np.any(np.abs(cells) > 1e-12, axis=1)]
    order = np.lexsort((-cells[:, 1], np.round(np.abs(cells[:, 1]), 9), np.round(-cells[:, 0], 9)))
    return cells[order[:n]]


def shape_offsets(shape: str, n_followers: int, spacing: float) -> np.ndarray:
    """Slots (n_followers, 2) [m] of a named shape in the formation frame (x ahead, y to port).

    The leader is at the origin and the nearest two slots (leader included) are ``spacing`` apart:

    * ``triangle``: rows behind the leader on an equilateral lattice (row r holds r + 1 slots,
      x = -r s sqrt(3)/2); two followers make the equilateral triangle of side s.
    * ``v``: two arms at 45 degrees behind the leader, s apart along each arm.
    * ``line_abreast``: abeam, alternately to port and starboard; ``column``: in line astern.
    * ``diamond``: a square lattice turned 45 degrees, the leader at the front vertex (three
      followers make the diamond of side s).
    * ``grid``: a square lattice behind the leader, ceil(sqrt(n + 1)) columns, the leader in the
      middle of the front row.
    """
    n, s = int(n_followers), float(spacing)
    if n < 0:
        raise ValueError(f"n_followers = {n_followers!r}: expected >= 0")
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"formation.spacing = {spacing!r}: expected a positive distance [m]")
    if n == 0:
        return np.zeros((0, 2))
    k = np.arange(1, n + 1)
    side = np.where(k % 2 == 1, 1.0, -1.0)  # alternate port / starboard
    rank = (k + 1) // 2
    if shape == "v":
        return s * _C45 * np.stack([-rank, side * rank], axis=1)
    if shape == "line_abreast":
        return s * np.stack([np.zeros(n), side * rank], axis=1)
    if shape == "column":
        return s * np.stack([-k, np.zeros(n)], axis=1).astype(float)
    rows = int(np.ceil(np.sqrt(2 * n + 2))) + 1
    if shape == "triangle":
        cells = [(-r * np.sqrt(0.75), r / 2 - j) for r in range(rows) for j in range(r + 1)]
        return s * _lattice(np.array(cells), n)
    side_len = int(np.ceil(np.sqrt(n + 1)))
    if shape == "diamond":
        ij = np.array([(i, j) for i in range(side_len) for j in range(side_len)], dtype=float)
        cells = np.stack([-(ij[:, 0] + ij[:, 1]) * _C45, (ij[:, 0] - ij[:, 1]) * _C45], axis=1)
        return s * _lattice(cells, n)
    if shape == "grid":
        centre = (side_len - 1) // 2
        cells = np.array([(-r, centre - c) for r in range(side_len) for c in range(side_len)], dtype=float)
        return s * _lattice(cells, n)
    raise ValueError(f"formation.shape = {shape!r}: expected one of {', '.join(SHAPES)}")


def rotate(psi, xy):
    """R(psi) xy for xy (..., 2) and psi broadcasting against xy.shape[:-1]."""
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], -1)

