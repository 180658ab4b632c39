"""Controller x observer comparisons on identical seeded conditions, and the fixed-time bounds.

Every combination runs the same scenario (same seed, initial states, disturbances and
references); only each vessel's ``controller.kind`` and ``observer.kind`` change (their other keys
are dropped, so each law runs with its documented default gains).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from usv_mj.analysis import tracking_metrics
from usv_mj.figures import paper_figures
from usv_mj.registry import CONTROLLERS, OBSERVERS
from usv_mj.run import simulate
from usv_mj.scenario import Scenario
from usv_mj.specs import SpecError

METRIC_COLUMNS = (("iae", "IAE [m s]"), ("ise", "ISE [m^2 s]"), ("itae", "ITAE [m s^2]"),
                  ("rms_after_t0", "RMS err after t0 [m]"), ("settling_time", "settling 0.05 m [s]"),
                  ("peak_tau", "peak abs(tau) X,Y,N"), ("control_energy", "energy [N^2 s]"),
                  ("chattering", "TV(tau) X,Y,N at the control rate"))


def variant(scenario: Scenario, controller: str | None, observer: str | None) -> Scenario:
    """``scenario`` with every closed-loop vessel's controller kind (default gains, its ``tau_max``
    kept) and every vessel's observer kind replaced: a new scenario, nothing built is modified.
    6-DOF vessels (the Otter) keep their own laws: the compared laws need a planar hull."""
    vessels = []
    for i, v in enumerate(scenario.vessels):
        changes = {}
        if v.definition.dynamics != "planar_3dof":
            vessels.append(v)
            continue
        if controller and v.controller.kind != "open_loop":
            tau_max = getattr(v.controller, "tau_max", None)
            table = {"kind": controller, **({"tau_max": list(tau_max)} if tau_max else {})}
            changes["controller"] = CONTROLLERS.parse(table, f"--controllers {controller}")
        if observer:
            changes["observer"] = OBSERVERS.parse({"kind": observer}, f"--observers {observer}")
        vessels.append(v.replace(**changes))
    return scenario.with_vessels(vessels)


def variants(scenario: Scenario, controllers, observers) -> list[tuple[str, Scenario]]:
    """(label, scenario) for every controller x observer combination (``observers`` None: the scenario's own)."""
    try:
        return [(controller + (f"+{observer}" if observer else ""), variant(scenario, controller, observer))
                for controller in controllers for observer in (observers or [None])]
    except SpecError as exc:
        raise ValueError(str(exc)) from None


def run_comparison(runs: list[tuple[str, Scenario]], out_dir: Path, *, progress=None) -> str:
    """Run every (label, scenario); write figures, comparison.md and comparison.json; return the table."""
    results, rows = {}, []
    t0 = runs[0][1].simulation.settle_after
    for label, scenario in runs:
        run_dir = Path(out_dir) / label
        run_dir.mkdir(parents=True, exist_ok=True)
        result, report = simulate(scenario, run_dir, progress=progress)
        arrays = result.arrays
        results[label] = arrays
        m = tracking_metrics(arrays["t"], arrays["eta"], arrays["eta_d"], arrays["tau"], t0=t0)
        m["chattering"] = result.total_variation[0]  # in the loop, every control period
        for i, name in enumerate(result.simulation.names):
            rows.append({"run": label, "vessel": name, "status": report["status"],
                         **{k: np.asarray(m[k][i]).tolist() for k, _ in METRIC_COLUMNS}})
    paper_figures(results, out_dir, names=result.simulation.names)
    (Path(out_dir) / "comparison.json").write_text(json.dumps(rows, indent=2, default=_json_float) + "\n")
    table = markdown_table(rows, t0) + "\n\n" + ranking_table(rows, t0)
    (Path(out_dir) / "comparison.md").write_text(table + "\n")
    table4 = table4_report(results)
    if table4:
        (Path(out_dir) / "table4.md").write_text(table4 + "\n")
        table = table4 + "\n\n" + table
    return table


# Li et al. (2023), Table 4, T = 10, 20, ..., 80 s: leader (Delta) and follower (Delta_i) rows,
# without / with the FT-DO, the error and its derivative.
PAPER_TABLE4 = {
    "leader norm(e) without": [0.1157, 0.2548, 0.3180, 0.3547, 0.4444, 0.5966, 0.7173, 0.7962],
    "leader norm(e) with FT-DO": [0.0043, 0.0260, 0.0049, 0.0240, 0.0035, 0.0211, 0.0067, 0.0244],
    "leader norm(e') without": [0.0360, 0.0274, 0.0194, 0.0264, 0.0279, 0.0275, 0.0195, 0.0200],
    "leader norm(e') with FT-DO": [0.0019, 0.0018, 0.0039, 0.0045, 0.0019, 0.0018, 0.0049, 0.0028],
    "follower norm(e) without": [0.0689, 0.2221, 0.0770, 0.2174, 0.0714, 0.2192, 0.0713, 0.2370],
    "follower norm(e) with FT-DO": [0.0053, 0.0158, 0.0036, 0.0128, 0.0035, 0.0100, 0.0058, 0.0126],
    "follower norm(e') without": [0.0392, 0.0363, 0.0400, 0.0381, 0.0372, 0.0446, 0.0392, 0.0486],
    "follower norm(e') with FT-DO": [0.0073, 0.0067, 0.0056, 0.0070, 0.0060, 0.0062, 0.0062, 0.0080],
}
TABLE4_TIMES = np.arange(10.0, 81.0, 10.0)


def table4_report(results: dict) -> str | None:
    """Table 4 beside ours: tracking-error norms at t = 10..80 s with and without an observer.

    Needs runs ``<controller>+none`` and ``<controller>+ftdo*`` of the first controller, 80 s; vessel 0
    plays the leader (d_leader) and vessel 1, if any, the follower (d_follower). norm(e) is the
    position error norm |eta - eta_d| (x, y, psi) and norm(e') that of eta' - eta_d'.
    """
    controller = next(iter(results)).split("+")[0]
    without = f"{controller}+none" if f"{controller}+none" in results else None
    withs = [k for k in results if k.startswith(f"{controller}+ftdo")]
    if without is None or not withs or results[without]["t"][-1] < TABLE4_TIMES[-1] - 1e-9:
        return None
    from usv_mj.hydrodynamics import rotation
    head = "| row | source | " + " | ".join(f"{t:g} s" for t in TABLE4_TIMES) + " |"
    lines = ["## Table 4: tracking-error norms with and without the observer (paper vs usv-mj)", "",
             head, "|" + "---|" * (2 + len(TABLE4_TIMES))]
    for j, role in enumerate(("leader", "follower")):
        for label in [without, *withs]:
            a = results[label]
            if a["eta"].shape[1] <= j:
                continue
            k = np.searchsorted(a["t"], TABLE4_TIMES - 1e-9)
            e = np.linalg.norm(a["eta"][k, j] - a["eta_d"][k, j], axis=-1)
            eta_dot = np.einsum("tij,tj->ti", rotation(a["eta"][k, j, 2]), a["nu"][k, j])
            de = np.linalg.norm(eta_dot - a["eta_d_dot"][k, j], axis=-1)
            tag = "without" if label == without else "with FT-DO"
            for name, values in ((f"{role} norm(e) {tag}", e), (f"{role} norm(e') {tag}", de)):
                paper = PAPER_TABLE4.get(name) if label in (without, withs[0]) else None
                if paper:
                    lines.append(f"| {name} | paper | " + " | ".join(f"{v:.4f}" for v in paper) + " |")
                lines.append(f"| {name} | {label} | " + " | ".join(f"{v:.3g}" for v in values) + " |")
    return "\n".join(lines)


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


def ranking(rows) -> dict[str, list[tuple[str, float]]]:
    """Per observer (the part of the run label after ``+``; "scenario's" without one): the
    controllers best first by their worst vessel's RMS position error after t0 [m]; a run that did
    not end ok ranks last (its error is inf)."""
    worst: dict[tuple[str, str], float] = {}
    for r in rows:
        controller, _, observer = r["run"].partition("+")
        err = r["rms_after_t0"] if r["status"] == "ok" and r["rms_after_t0"] is not None else np.inf
        key = (observer or "scenario's", controller)
        worst[key] = max(worst.get(key, -np.inf), float(err) if np.isfinite(err) else np.inf)
    out: dict[str, list] = {}
    for (observer, controller), err in worst.items():
        out.setdefault(observer, []).append((controller, err))
    return {o: sorted(v, key=lambda cv: cv[1]) for o, v in out.items()}


def ranking_table(rows, t0) -> str:
    """Markdown: the ranking of :func:`ranking`, one line per observer."""
    lines = [f"| observer | controllers, best first (worst vessel's RMS position error after {t0:g} s [m]) |",
             "|---|---|"]
    for observer, order in ranking(rows).items():
        lines.append(f"| {observer} | " + " < ".join(f"{c} ({_fmt(e)})" for c, e in order) + " |")
    return "\n".join(lines)


def bounds_report(scenario, *, eps_observer=0.05, eps_surface=0.05) -> str:
    """The fixed-time bounds (:func:`usv_mj.analysis.bounds_report`: Table 2's gains and each
    group's own, every row labelled with the gains it uses) beside the times measured in a run of
    ``scenario`` [s]."""
    from usv_mj.analysis import bounds_report as bounds_table
    from usv_mj.controllers import FTFISMGains
    from usv_mj.observers import FTDOGains
    from usv_mj.sim import Simulation
    sim = Simulation(scenario)
    a = sim.run().arrays
    t = a["t"]
    lines = [f"# Fixed-time bounds and measured times: {scenario.name}", ""]
    for g in sim.groups:
        og, cg = getattr(g.observer, "gains", None), getattr(g.controller, "gains", None)
        og, cg = (og if isinstance(og, FTDOGains) else None), (cg if isinstance(cg, FTFISMGains) else None)
        if og is not None or cg is not None:  # no fixed-time bound beside an ESO and backstepping
            lines += [f"## bounds: observer {g.observer.name}, controller {g.controller.name}", "",
                      bounds_table(og, cg), ""]
        for i in g.index:
            est = np.linalg.norm(a["delta_hat"][:, i] - a["delta"][:, i], axis=-1)
            s = np.linalg.norm(a["s"][:, i], axis=-1) if "s" in a else np.full_like(t, np.nan)
            pos = np.linalg.norm(a["eta"][:, i, :2] - a["eta_d"][:, i, :2], axis=-1)
            lines += [f"## measured: {sim.names[i]} (observer {g.observer.name}, controller {g.controller.name})", "",
                      "| quantity | time [s] |", "|---|---|",
                      f"| observer error < {eps_observer} (and stays) | {_fmt(_settle(t, est, eps_observer))} |",
                      f"| \\|S\\| < {eps_surface} (and stays) | {_fmt(_settle(t, s, eps_surface))} |",
                      f"| position error < 0.05 m (and stays) | {_fmt(_settle(t, pos, 0.05))} |", ""]
    return "\n".join(lines)


def _settle(t, err, eps) -> float:
    bad = np.flatnonzero(~(err < eps))
    if bad.size == 0:
        return float(t[0])
    return float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else float("nan")
