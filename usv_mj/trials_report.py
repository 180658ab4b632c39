"""The manoeuvring trials' report: ``report.md`` (quantities, IMO MSC.137(76) criteria, figures),
``trials.json`` (every quantity) and the figures, from :func:`usv_mj.trials.run_all`."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from usv_mj import trials

__all__ = ["write_report", "table_rows", "spiral_lines"]

_UNITS = {"advance": "m", "transfer": "m", "tactical_diameter": "m", "turning_radius": "m", "speed_loss": "-",
          "advance_L": "L", "tactical_diameter_L": "L", "initial_turning_time": "s", "first_overshoot": "deg",
          "second_overshoot": "deg", "initial_turning_distance": "m", "track_reach": "m", "steady_rate": "rad/s",
          "residual_rate": "rad/s", "eigenvalue": "1/s", "final_rate": "rad/s", "rate_at_reversal": "rad/s",
          "separatrix_rate": "rad/s"}


_COMPUTED = ("separatrix_rate", "loop_width_deg", "loop_width_N", "loop_height")  # nan: not computed (6-DOF)


def _fmt(value, name: str = "") -> str:
    if not np.isfinite(value):
        return "not computed (6-DOF hull)" if name in _COMPUTED else "not reached"
    return f"{value:.4g}"


def table_rows(q: dict) -> list[str]:
    """Markdown rows ``| trial | quantity | value | unit |`` (spiral rates left to their own table)."""
    rows = ["| trial | quantity | value | unit |", "|---|---|---|---|"]
    for key, value in q.items():
        trial, name = key.split(".", 1)
        if trial != "spiral":
            rows.append(f"| {trial} | {name} | {_fmt(value, name)} | {_UNITS.get(name, '')} |")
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
    names.append(_spiral_figure(plt, runs["spiral"], out))
    return names


def _spiral_figure(plt, spiral: dict, out: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 4))
    curve = spiral["curve"]
    if curve is not None:
        ax.plot(curve["delta_deg"], curve["r"], "k-", lw=0.8, label="steady turns (reverse spiral curve)")
    for name, marker in (("down", "v"), ("up", "^")):
        angles, rates = spiral["branches"][name]
        ax.plot(angles, rates, marker + "-", label=f"spiral {name}: hard over {'port -> stbd' if name == 'down' else 'stbd -> port'}")
    ax.axvspan(-trials.HARD_OVER_DEG, trials.HARD_OVER_DEG, color="0.9", zorder=0, label="steering range")
    ax.set(xlabel="steering angle equivalent 35 N / N_35 [deg]", ylabel="steady r [rad/s]",
           title="spiral both ways", xlim=(-3 * trials.HARD_OVER_DEG, 3 * trials.HARD_OVER_DEG))
    ax.legend(fontsize=7)
    return _save(fig, out / "spiral.png")


def spiral_lines(q: dict, spiral: dict) -> list[str]:
    """The spiral's table (both branches) and the loop's width, as Markdown lines."""
    lines = ["## Spiral both ways (steady yaw rate at the end of each hold)", "",
             "| steering [deg] | r, from hard over port [rad/s] | r, from hard over stbd [rad/s] |", "|---|---|---|"]
    for angle in trials.SPIRAL_DEG:
        lines.append(f"| {angle:+g} | {q[f'spiral.rate_{angle:+g}deg_down']:.4g} | {q[f'spiral.rate_{angle:+g}deg_up']:.4g} |")
    width, half = q["spiral.loop_width_deg"], q["spiral.loop_width_deg"] / 2
    gap = q["spiral.rate_+0deg_down"] - q["spiral.rate_+0deg_up"]
    lines += ["", f"The two branches differ at zero steering by {gap:.4g} rad/s (simulated)."]
    if not np.isfinite(width):
        return lines + ["The steady-turn curve is not solved for a 6-DOF hull (the simulated branches only)."]
    lines += [f"Hysteresis loop of the steady-turn curve: width {width:.4g} deg equivalent "
              f"({q['spiral.loop_width_N']:.4g} N m), height {q['spiral.loop_height']:.4g} rad/s at zero steering."]
    if half > trials.HARD_OVER_DEG:
        lines.append(f"The loop reaches +-{half:.4g} deg, beyond hard over (+-{trials.HARD_OVER_DEG:g} deg): no steering "
                     "the thrusters give at X_0 reverses a steady turn, so the zig-zags never come back "
                     "(their overshoots are 'not reached'; the heading keeps turning at `final_rate`): at the "
                     "reversal the yaw rate (`rate_at_reversal`) is already beyond the unstable steady turn of the "
                     "reversed steering (`separatrix_rate`).")
    elif half > 0:
        lines.append(f"Steering inside +-{half:.4g} deg does not reverse a steady turn.")
    return lines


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
    lines += ["", *spiral_lines(q, runs["spiral"])]
    lines += ["", *[f"![{name}]({name})" for name in figures], "",
              "Logs: one MCAP per trial (the quantities in the event channel `/trials/results`)."]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
