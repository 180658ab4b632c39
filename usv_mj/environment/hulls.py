"""The hull geometry the disturbances need of each vessel, and vessels grouped by hull.

A field (wind, waves) is one model shared by the vessels whose specs are identical; its loads
depend on each vessel's own geometry, which the vessel definition supplies: an object with
``wind`` (a :class:`usv_mj.environment.wind.WindLoadParams`) and ``waves`` (a
:class:`usv_mj.environment.waves.BoxHull`) per vessel. :class:`HullGeometry` is such an object.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

__all__ = ["HullGeometry", "by_hull", "per_hull"]


@dataclass(frozen=True)
class HullGeometry:
    """One vessel's geometry as the disturbances see it: wind-load data and the wave box."""

    wind: Any   # WindLoadParams
    waves: Any  # BoxHull


def by_hull(hulls, single: type) -> tuple[tuple[Any, ...], tuple[np.ndarray | None, ...]]:
    """The distinct hulls of ``hulls`` (one ``single`` instance, or one per vessel) in order of
    first occurrence, and the vessel rows of each; the rows are ``(None,)`` when every vessel has
    the same hull (the loads are then computed on whole arrays, as for one vessel)."""
    hulls = (hulls,) if isinstance(hulls, single) else tuple(hulls)
    if not hulls or not all(isinstance(h, single) for h in hulls):
        raise TypeError(f"expected a {single.__name__} or a sequence of them, got {hulls!r}")
    distinct = tuple(dict.fromkeys(hulls))
    if len(distinct) == 1:
        return distinct, (None,)
    return distinct, tuple(np.array([i for i, h in enumerate(hulls) if h == d]) for d in distinct)


def per_hull(hull_rows: Sequence[np.ndarray | None], n: int, compute) -> np.ndarray:
    """``compute(rows, i)`` -> the loads of hull ``i`` on its vessel ``rows``, assembled into (n, 3);
    with one hull, ``compute(..., 0)`` on the whole arrays (``...`` indexes everything)."""
    if hull_rows[0] is None:
        return compute(Ellipsis, 0)
    out = np.empty((n, 3))
    for i, rows in enumerate(hull_rows):
        out[rows] = compute(rows, i)
    return out
