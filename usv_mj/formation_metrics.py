"""Formation metrics (outputs): each follower's error against the leader's actual pose, its RMS,
settling time and final value over a run."""
from __future__ import annotations

import numpy as np

from usv_mj.analysis import SETTLING_BAND, settling_time
from usv_mj.formation import Formation
from usv_mj.formation.shapes import rotate

__all__ = ["formation_error", "formation_metrics"]


def formation_error(eta: np.ndarray, formation: Formation) -> np.ndarray:
    """|p_i - (p_L + o_i)| [m], shape (T, k): each follower against the leader's ACTUAL position
    (and, with ``frame = "leader"``, actual heading), not against its reference slot.
    ``eta`` (T, n, 3) logged poses."""
    eta = np.asarray(eta, dtype=float)
    lead = eta[:, formation.leader]
    offsets = formation.offsets
    slot_offsets = (np.broadcast_to(offsets, (len(eta),) + offsets.shape) if formation.frame == "world"
                    else rotate(lead[:, 2:3], offsets))
    slots = lead[:, None, :2] + slot_offsets
    return np.linalg.norm(eta[:, formation.followers, :2] - slots, axis=-1)


def formation_metrics(result, formation: Formation | None, *, settle_after: float,
                      band: float | None = None) -> dict | None:
    """Per follower: RMS formation error after ``settle_after`` [m], its settling time to
    ``band`` [m] (default analysis.SETTLING_BAND) [s] and final value [m]; None without a
    formation. ``result``: a :class:`usv_mj.sim.RunResult`; ``formation``: the run's
    :class:`Formation` (``result.simulation.formation``)."""
    sim = result.simulation
    if formation is None:
        return None
    t, eta = result.arrays["t"], result.arrays["eta"]
    err = formation_error(eta, formation)
    late = t >= settle_after
    rms = np.sqrt(np.mean(err[late] ** 2, axis=0)) if late.any() else np.full(err.shape[1], np.nan)
    settle = settling_time(t, err, SETTLING_BAND if band is None else band)
    out = {}
    for j, i in enumerate(formation.followers):
        out[sim.names[i]] = {"formation_rms_error": _finite(rms[j]), "formation_settling_time": _finite(settle[j]),
                             "formation_final_error": _finite(err[-1, j]) if len(err) else None}
    return {"leader": sim.names[formation.leader], "frame": formation.frame, "source": formation.source,
            "followers": out}


def _finite(x):
    x = float(x)
    return x if np.isfinite(x) else None
