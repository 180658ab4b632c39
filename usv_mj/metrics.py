"""metrics.json of a run: per-vessel tracking metrics and fleet-level separation and contacts;
why a run ended early (``status`` ok / diverged / stopped, ``stop_reason``) and the first
excursion of each vessel beyond its hull's validity envelope (``envelope_excursions``: t, vessel,
quantity, value, envelope, unit; checked at the log rate)."""
from __future__ import annotations

import warnings

import numpy as np

from usv_mj.analysis import tracking_metrics
from usv_mj.formation_metrics import formation_metrics

_MAX_SEPARATION_SAMPLES = 2000  # min_separation looks at about this many instants of a run

# Digits metrics.json keeps (:func:`rounded`): simulated times to the log's resolution, 1 ns
# (a 1 ms step summed 80 000 times gives 80.00000000001793 s; no time of a run means more than
# its nanoseconds); wall-clock times to 1 ms; every other number to 6 significant digits
# (errors, forces, energies: no metric is known to better than 1e-6 relative; the console and
# README print 4).
TIME_DECIMALS = 9
WALL_DECIMALS = 3
SIGNIFICANT_DIGITS = 6
_SIM_TIMES = {"t", "time", "duration", "settle_after", "diverged_at", "stopped_at"}
_WALL_TIMES = {"wall_time"}


def _clean(value):
    """JSON-safe: arrays to lists, non-finite numbers (e.g. never settled) to None."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return float(arr) if np.isfinite(arr) else None
    return [_clean(x) for x in arr]


def rounded(value, key: str = ""):
    """``value`` (a metrics report, or any part of one) with every float rounded by its key:
    simulated times (``t``, ``duration``, ``*_time``, ...) to :data:`TIME_DECIMALS` decimals,
    ``wall_time`` to :data:`WALL_DECIMALS`, anything else to :data:`SIGNIFICANT_DIGITS`
    significant digits; ints, strings, None unchanged; lists take their key's rule."""
    if isinstance(value, dict):
        return {k: rounded(v, k) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [rounded(v, key) for v in value]
    if isinstance(value, bool) or not isinstance(value, (float, np.floating)) or not np.isfinite(value):
        return value
    if key in _WALL_TIMES:
        return round(float(value), WALL_DECIMALS)
    if key in _SIM_TIMES or key.endswith("_time"):
        return round(float(value), TIME_DECIMALS) + 0.0  # + 0.0: no -0.0
    return float(f"{float(value):.{SIGNIFICANT_DIGITS}g}") + 0.0


def min_separation(eta: np.ndarray) -> tuple[float, float]:
    """(smallest distance between any two vessel origins [m], when [index]) over a run (T, n, 3)."""
    n = eta.shape[1]
    if n < 2:
        return float("inf"), 0
    xy = eta[:, :, :2]
    iu = np.triu_indices(n, 1)
    best, when = np.inf, 0
    for k in range(0, len(xy), max(1, len(xy) // _MAX_SEPARATION_SAMPLES)):
        d = np.linalg.norm(xy[k, :, None] - xy[k, None], axis=-1)[iu].min()
        if d < best:
            best, when = d, k
    return float(best), when


def _vessel_metrics(arrays: dict, m: dict, i: int, closed: bool, late: np.ndarray, tv) -> dict:
    """Vessel ``i``'s entry: effort always (``chattering``: the total variation of the applied
    tau per axis at the control rate, ``chattering_commanded`` that of the commanded tau; ``tv``
    is ``RunResult.total_variation``); tracking if it follows a reference (``closed``); the
    observer's error after ``settle_after`` (``late``) if it has one."""
    entry = {"peak_tau": _clean(m["peak_tau"][i]), "control_energy": _clean(m["control_energy"][i]),
             "chattering": _clean(tv[0, i]), "chattering_commanded": _clean(tv[1, i])}
    if closed:
        final = np.linalg.norm(arrays["eta"][-1, i, :2] - arrays["eta_d"][-1, i, :2])
        entry.update({"rms_position_error": _clean(m["rms_after_t0"][i]),
                      "settling_time": _clean(m["settling_time"][i]),
                      "iae": _clean(m["iae"][i]), "ise": _clean(m["ise"][i]),
                      "itae": _clean(m["itae"][i]), "final_position_error": _clean(final)})
    if "delta_hat" in arrays and closed and late.any():
        err = arrays["delta_hat"][:, i] - arrays["delta"][:, i]
        entry["observer_rms_error"] = _clean(np.sqrt(np.mean(np.sum(err[late] ** 2, -1))))
        entry["disturbance_rms"] = _clean(
            np.sqrt(np.mean(np.sum(arrays["delta"][late, i] ** 2, -1))))
    return entry


def run_metrics(result, *, settle_after: float) -> dict:
    """The report of a run (``RunResult``); tracking metrics are taken after ``settle_after`` [s]."""
    arrays, sim = result.arrays, result.simulation
    t = arrays["t"]
    closed = {i for ref, index in sim.references for i in index}
    with warnings.catch_warnings():  # a run shorter than settle_after has no RMS window: NaN -> null
        warnings.simplefilter("ignore", RuntimeWarning)
        m = tracking_metrics(t, arrays["eta"], arrays["eta_d"], arrays["tau"], t0=settle_after)
    late = t >= settle_after
    vessels = {name: _vessel_metrics(arrays, m, i, i in closed, late, result.total_variation)
               for i, name in enumerate(sim.names)}
    separation, k = min_separation(arrays["eta"])
    ended = result.diverged or result.stopped
    report = {
        "scenario": sim.scenario.name, "seed": sim.seed, "status": result.status,
        "diverged_at": result.diverged.time if result.diverged else None,
        "stopped_at": result.stopped.time if result.stopped else None,
        "stop_reason": str(ended) if ended else None,
        "envelope_excursions": result.envelope_excursions,
        "duration": float(t[-1]) if len(t) else 0.0, "settle_after": settle_after,
        "vessels": vessels,
        "fleet": {"min_separation": _clean(separation),
                  "min_separation_time": float(t[k]) if len(t) else None,
                  "collisions": len(sim.contacts.events), "contact_events": sim.contacts.events},
    }
    formation = formation_metrics(result, result.simulation.formation, settle_after=settle_after)
    if formation is not None:
        report["formation"] = formation
    return report
