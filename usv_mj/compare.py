"""Controller x observer comparisons on identical seeded conditions, and the fixed-time bounds.

Every combination runs the same scenario (same seed, initial states, disturbances and
references); only each vessel's ``controller.kind`` and ``observer.kind`` change (their other keys
are dropped, so each law runs with its documented default gains).
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np

from usv_mj.analysis import paper_figures, theoretical_bounds, tracking_metrics

METRIC_COLUMNS = (("iae", "IAE [m s]"), ("ise", "ISE [m^2 s]"), ("itae", "ITAE [m s^2]"),
                  ("rms_after_t0", "RMS err after t0 [m]"), ("settling_time", "settling 0.05 m [s]"),
                  ("peak_tau", "peak |tau| X,Y,N"), ("control_energy", "energy [N^2 s]"),
                  ("chattering", "TV(tau) X,Y,N"))


def variant(scenario, controller: str | None, observer: str | None):
    """A copy of ``scenario`` with every closed-loop vessel's controller/observer kind replaced."""
    clone = copy.deepcopy(scenario)
    for v in clone.vessels:
        if controller and v["controller"]["kind"] != "open_loop":
            tau_max = v["controller"].get("tau_max")
            v["controller"] = {"kind": controller, **({"tau_max": tau_max} if tau_max else {})}
        if observer:
            v["observer"] = {"kind": observer}
    return clone


def run_comparison(scenario, controllers, observers, out_dir: Path, *, quiet=True) -> str:
    """Run every combination; write figures, comparison.md and comparison.json; return the table."""
    from usv_mj.cli import simulate
    observers = observers or [None]
    results, rows = {}, []
    t0 = scenario.simulation["settle_after"]
    for controller in controllers:
        for observer in observers:
            label = controller + (f"+{observer}" if observer else "")
            run_dir = Path(out_dir) / label
            run_dir.mkdir(parents=True, exist_ok=True)
            result, report = simulate(variant(scenario, controller, observer), run_dir, quiet=quiet, label=label)
            arrays = result.arrays
            results[label] = arrays
            m = tracking_metrics(arrays["t"], arrays["eta"], arrays["eta_d"], arrays["tau"], t0=t0)
            for i, name in enumerate(result.simulation.names):
                rows.append({"run": label, "vessel": name, "status": report["status"],
                             **{k: np.asarray(m[k][i]).tolist() for k, _ in METRIC_COLUMNS}})
    paper_figures(results, out_dir)
    (Path(out_dir) / "comparison.json").write_text(json.dumps(rows, indent=2, default=_json_float) + "\n")
    table = markdown_table(rows, t0)
    (Path(out_dir) / "comparison.md").write_text(table + "\n")
    return table


def _json_float(x):
    return None if not np.isfinite(x) else float(x)


def _fmt(value) -> str:
    if isinstance(value, list):
        return ", ".join(_fmt(v) for v in value)
    if value is None or not np.isfinite(value):
        return "never"
    return f"{value:.4g}"


def markdown_table(rows, t0) -> str:
    head = "| run | vessel | status | " + " | ".join(h.replace("t0", f"{t0:g} s") for _, h in METRIC_COLUMNS) + " |"
    sep = "|" + "---|" * (3 + len(METRIC_COLUMNS))
    body = [f"| {r['run']} | {r['vessel']} | {r['status']} | " + " | ".join(_fmt(r[k]) for k, _ in METRIC_COLUMNS) + " |"
            for r in rows]
    return "\n".join([head, sep, *body])


def bounds_report(scenario, *, eps_observer=0.05, eps_surface=0.05) -> str:
    """Theoretical bounds for each vessel's configured gains beside the measured times [s]."""
    from usv_mj.sim import Simulation
    sim = Simulation(scenario)
    result = sim.run()
    a = result.arrays
    t = a["t"]
    lines = [f"# Fixed-time bounds and measured times: {scenario.name}", ""]
    for g in sim.groups:
        og = getattr(g.observer, "gains", None)
        cg = getattr(g.controller, "gains", None)
        try:
            bounds = theoretical_bounds(og if _is_ftdo(og) else None, cg if _is_ftfism(cg) else None)
        except (TypeError, AttributeError):
            continue
        for i in g.index:
            name = sim.names[i]
            est = np.linalg.norm(a["delta_hat"][:, i] - a["delta"][:, i], axis=-1)
            s = np.linalg.norm(a["s"][:, i], axis=-1) if "s" in a else np.full_like(t, np.nan)
            pos = np.linalg.norm(a["eta"][:, i, :2] - a["eta_d"][:, i, :2], axis=-1)
            lines += [f"## {name} (observer {g.observer.name}, controller {g.controller.name})", "",
                      "| quantity | bound / time [s] |", "|---|---|"]
            lines += [f"| bound: {k} | {_fmt(v)} |" for k, v in bounds.items()]
            lines += [f"| measured: observer error < {eps_observer} (and stays) | {_fmt(_settle(t, est, eps_observer))} |",
                      f"| measured: \\|S\\| < {eps_surface} (and stays) | {_fmt(_settle(t, s, eps_surface))} |",
                      f"| measured: position error < 0.05 m (and stays) | {_fmt(_settle(t, pos, 0.05))} |", ""]
    return "\n".join(lines)


def _settle(t, err, eps) -> float:
    bad = np.flatnonzero(~(err < eps))
    if bad.size == 0:
        return float(t[0])
    return float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else float("nan")


def _is_ftdo(g) -> bool:
    return type(g).__name__ == "FTDOGains"


def _is_ftfism(g) -> bool:
    return type(g).__name__ == "FTFISMGains"
