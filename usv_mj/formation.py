"""Leader-follower formations: the followers' references from the leader's (the paper's scheme).

A follower i tracks the leader's reference shifted by an offset p_i: in the world frame
(``frame = "world"``, the paper: the triangle keeps its orientation) or in the leader's heading
frame (``frame = "leader"``: the offset turns with the reference heading, and its derivatives
carry the rotation terms exactly). ``source = "measured"`` builds it from the leader's measured
state instead (the formation then waits for a leader that lags).
"""
from __future__ import annotations

import numpy as np

SHAPES = ("triangle", "line_abreast", "column", "v", "diamond", "grid", "custom")


def shape_offsets(shape: str, n_followers: int, spacing: float) -> np.ndarray:
    """Offsets (n_followers, 2) [m] of a named shape, in the formation frame (x ahead, y to port)."""
    k = np.arange(1, n_followers + 1)
    side = np.where(k % 2 == 1, 1.0, -1.0)  # alternate port / starboard
    rank = (k + 1) // 2
    if shape in ("triangle", "v"):
        return np.stack([-spacing * rank, side * spacing * rank], axis=1)
    if shape == "line_abreast":
        return np.stack([np.zeros(n_followers), side * spacing * rank], axis=1)
    if shape == "column":
        return np.stack([-spacing * k, np.zeros(n_followers)], axis=1)
    if shape == "diamond":
        base = np.array([[-1.0, 1.0], [-1.0, -1.0], [-2.0, 0.0]]) * spacing
        rings = (np.arange(n_followers) // 3) + 1
        return base[np.arange(n_followers) % 3] * rings[:, None]
    if shape == "grid":
        cols = int(np.ceil(np.sqrt(n_followers + 1)))
        cells = np.arange(1, n_followers + 1)
        row, col = cells // cols, cells % cols
        return np.stack([-spacing * row, -spacing * (col - (cols - 1) / 2)], axis=1)
    raise ValueError(f"formation.shape = {shape!r}: expected one of {', '.join(SHAPES)}")


def follower_offsets(formation: dict, leader: str, followers: list[str]) -> np.ndarray:
    shape = formation.get("shape", "triangle")
    if shape == "custom":
        offsets = formation.get("offsets", {})
        missing = [f for f in followers if f not in offsets]
        if missing:
            raise ValueError(f"formation.offsets: no offset for {missing[0]!r}; expected one [dx, dy] per follower")
        return np.array([offsets[f] for f in followers], dtype=float).reshape(len(followers), 2)
    spacing = float(formation.get("spacing", 5.0))
    if spacing <= 0:
        raise ValueError(f"formation.spacing = {spacing!r}: expected a positive distance [m]")
    return shape_offsets(shape, len(followers), spacing)


def build_references(scenario, make_reference) -> list[tuple[object, np.ndarray]]:
    """(reference, vessel indices) pairs; followers of a formation share one vectorized reference."""
    from usv_mj.guidance import Offset
    names = scenario.vessel_names
    formation = scenario.formation
    pairs = []
    followers: list[int] = []
    if formation is not None:
        leader = names.index(formation["leader"])
        followers = [i for i, v in enumerate(scenario.vessels) if i != leader and v["reference"] is None]
        if scenario.vessels[leader]["reference"] is None:
            raise ValueError(f"formation.leader = {formation['leader']!r}: the leader needs a reference")
        frame = formation.get("frame", "world")
        if frame not in ("world", "leader"):
            raise ValueError(f"formation.frame = {frame!r}: expected 'world' or 'leader'")
        if formation.get("source", "reference") not in ("reference", "measured"):
            raise ValueError(f"formation.source = {formation.get('source')!r}: expected 'reference' or 'measured'")
        base = make_reference(scenario.vessels[leader]["reference"])
        offsets = follower_offsets(formation, names[leader], [names[i] for i in followers])
        for i, offset in zip(followers, offsets):
            pairs.append((Offset(base, offset, frame="heading" if frame == "leader" else "world"), np.array([i])))
    for i, v in enumerate(scenario.vessels):
        if v["reference"] is not None:
            pairs.append((make_reference(v["reference"]), np.array([i])))
    return pairs
