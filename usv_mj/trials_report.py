"""The manoeuvring trials' report: ``report.md`` (quantities, IMO MSC.137(76) criteria, figures),
``trials.json`` (every quantity) and the figures, from :func:`usv_mj.trials.run_all`."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from usv_mj import trials

__all__ = ["write_report", "table_rows"]

_UNITS = {"advance": "m", "transfer": "m", "tactical_diameter": "m", "turning_radius": "m", "speed_loss": "-",
          "advance_L": "L", "tactical_diameter_L": "L", "initial_turning_time": "s", "first_overshoot": "deg",
          "second_overshoot": "deg", "initial_turning_distance": "m", "track_reach": "m", "steady_rate": "rad/s",
          "residual_rate": "rad/s", "eigenvalue": "1/s"}


def _fmt(value) -> str:
    return "not reached" if not np.isfinite(value) else f"{value:.4g}"


def table_rows(q: dict) -> list[str]:
    """Markdown rows ``| trial | quantity | value | unit |`` (spiral rates left to their own table)."""
    rows = ["| trial | quantity | value | unit |", "|---|---|---|---|"]
    for key, value in q.items():
        trial, name = key.split(".", 1)
        if trial != "spiral":
            rows.append(f"| {trial} | {name} | {_fmt(value)} | {_UNITS.get(name, '')} |")
    return rows


def _figures(runs: dict, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = []
    fig, ax = plt.subplots(figsize=(5, 5))
    for key in ("turning", "pull_out"):
        eta = runs[key]["eta"]
        ax.plot(eta[:, 0], eta[:, 1], label=key)
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="turning circle and pull-out (hard over)")
    ax.legend()
    names.append(_save(fig, out / "turning.png"))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for key in ("zigzag10", "zigzag20"):
        r = runs[key]
        ax.plot(r["t"], np.degrees(np.unwrap(r["eta"][:, 2]) - r["eta"][0, 2]), label=f"{key}: heading change")
    ax.set(xlabel="t [s]", ylabel="deg", title="zig-zag")
    ax.legend()
    names.append(_save(fig, out / "zigzag.png"))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for key in ("stopping", "crash_stop"):
        ax.plot(runs[key]["t"], runs[key]["nu"][:, 0], label=key)
    ax.set(xlabel="t [s]", ylabel="u [m/s]", title="stopping")
    ax.legend()
    names.append(_save(fig, out / "stopping.png"))
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(runs["spiral"]["angle_deg"], runs["spiral"]["rate"], "o-")
    ax.set(xlabel="steering angle equivalent [deg]", ylabel="steady r [rad/s]", title="spiral")
    names.append(_save(fig, out / "spiral.png"))
    return names


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path.name


def write_report(s: trials.TrialSetup, q: dict, runs: dict, out: Path) -> Path:
    """report.md, trials.json and the figures in ``out``; returns the report's path."""
    (out / "trials.json").write_text(json.dumps({"setup": s.__dict__, "quantities": q}, indent=2,
                                                default=float) + "\n")
    figures = _figures(runs, out)
    lines = [f"# Manoeuvring trials: {s.vessel}", "",
             f"Steering input: {s.steering()}. Approach speed u_0 = {s.speed:.4g} m/s, L = {s.length:.4g} m, "
             f"L/V = {s.length / s.speed:.3g} s; crash stop at X = {s.astern_force:.4g} N (full astern).", "",
             *table_rows(q), "", f"## {trials.IMO} criteria", "", "| criterion | value | limit | pass |",
             "|---|---|---|---|"]
    for name, value, limit, ok in trials.imo_criteria(q, s.length, s.speed):
        lines.append(f"| {name} | {_fmt(value)} | {limit} | {'yes' if ok else 'no'} |")
    lines += ["", "## Spiral (steady yaw rate)", "", "| steering [deg] | r [rad/s] |", "|---|---|"]
    lines += [f"| {a:+g} | {r:.4g} |" for a, r in zip(runs["spiral"]["angle_deg"], runs["spiral"]["rate"])]
    lines += ["", *[f"![{name}]({name})" for name in figures], "",
              "Logs: one MCAP per trial (the quantities in the event channel `/trials/results`)."]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
