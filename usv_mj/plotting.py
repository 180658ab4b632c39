"""Figures from any log: the control-stack figures of a run, long after it ran."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from usv_mj.figures import paper_figures
from usv_mj.recording import read

_FIELDS = ("eta", "nu", "tau", "eta_d", "eta_d_dot", "delta", "delta_hat")


def arrays_from_log(path) -> dict[str, np.ndarray]:
    """A log's state channels stacked as the simulator's arrays: t (T,), fields (T, n, 3) (6-DOF
    vessels: the planar view of their eta, nu)."""
    per_vessel = read(path)
    names = list(per_vessel)
    length = min(len(per_vessel[n]["t"]) for n in names)
    out = {"t": per_vessel[names[0]]["t"][:length]}
    for key in _FIELDS:
        if all(key in per_vessel[n] for n in names):
            out[key] = np.stack([_planar(key, per_vessel[n][key][:length]) for n in names], axis=1)
    return out


def _planar(key: str, value: np.ndarray) -> np.ndarray:
    """A 6-DOF vessel's eta, nu (T, 6) as the planar view [x, y, psi], [u, v, r] (T, 3) the figures draw."""
    return value[:, (0, 1, 5)] if key in ("eta", "nu") and value.shape[1] == 6 else value


def figures_from_log(path, out_dir) -> list[Path]:
    arrays = arrays_from_log(path)
    missing = [k for k in _FIELDS if k not in arrays]
    if missing:
        raise ValueError(f"{path}: the log has no {', '.join(missing)} (not a usv-mj state log?)")
    return paper_figures({Path(path).parent.name or "run": arrays}, out_dir)
