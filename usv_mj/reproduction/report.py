"""``usv-mj reproduce``: every table, figure and number the README and docs/paper.md quote about
the paper (Li et al. 2023), regenerated into one Markdown file with the command line of each.

:func:`reproduce` writes ``OUT/REPRODUCTION.md`` and, per section, the runs' folders (logs,
``metrics.json``, ``comparison.md``, figures). ``quick`` runs every simulation for
:data:`QUICK_DURATION` seconds (the numbers are then not the paper's; the structure, the
commands and the closed-form bounds are the same): ``tests/test_reproduce.py`` runs it so.
The README's numbers about the paper are copied from a full run's output
(``docs/reproduction/REPRODUCTION.md``); the test checks that each is present there.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["reproduce", "SECTIONS", "QUICK_DURATION", "OBSERVERS", "CONTROLLERS"]

QUICK_DURATION = 2.0  # [s] every simulation under --quick
OBSERVERS = ("none", "ftdo", "ftdo_paper", "ftdo_oracle")
CONTROLLERS = ("ftfism", "backstepping", "tsm")
CHATTER_DURATION = 20.0  # [s] issue 12 item 3's window
FORMATIONS = ("paper_fig13_15_formation", "paper_fig13_15_formation_saturated",
              "paper_fig13_15_formation_saturated_antiwindup")


def _g(v) -> str:
    """Numbers as every table here prints them: 4 significant digits, 'never' for inf/None."""
    if v is None or not np.isfinite(v):
        return "never"
    return f"{v:.4g}"


def _load(name, quick, duration=None):
    from usv_mj.scenario import load
    sc = load(name)
    duration = QUICK_DURATION if quick else duration
    if duration is None:
        return sc
    return sc.with_simulation(duration=duration, settle_after=min(sc.simulation.settle_after, duration / 2))


def _cmd(text: str, quick: bool, duration=None) -> str:
    d = QUICK_DURATION if quick else duration
    return f"`{text}" + (f" --duration {d:g}" if d is not None else "") + "`"


def bounds_section(out: Path, quick: bool) -> tuple[str, str, str]:
    """Eq. 20 (Theorem 1) and eq. 36 (Lemma 2) for Table 2's gains and the project `ftdo`."""
    from usv_mj.analysis import bounds_report
    from usv_mj.controllers.ftfism import FTFISMGains
    from usv_mj.observers import FTDOGains
    return ("Fixed-time bounds (eq. 20, eq. 36)", "`usv-mj bounds paper_fig07_09_backstepping`",
            bounds_report(FTDOGains.default(), FTFISMGains.paper()))


def _comparison(name, out, quick, controllers, observers):
    from usv_mj import compare
    runs = compare.variants(_load(name, quick), list(controllers), list(observers))
    return compare.run_comparison(runs, out)


def comparison_section(name: str, title: str):
    def section(out: Path, quick: bool):
        folder = out / name
        command = (f"usv-mj compare {name} --controllers {','.join(CONTROLLERS)} "
                   f"--observers {','.join(OBSERVERS)} --out {folder}")
        body = _comparison(name, folder, quick, CONTROLLERS, OBSERVERS)
        figures = ", ".join(f"[{p}]({folder.name}/{p}.png)" for p in ("usv0_track", "usv0_position", "usv0_velocity"))
        return title, _cmd(command, quick), body + f"\n\nFigures: {figures}."
    return section


def chattering_section(out: Path, quick: bool):
    """Total variation of the applied tau at the control rate, FTFISM against backstepping."""
    from usv_mj import compare
    from usv_mj.sim import Simulation
    name = "paper_fig07_09_backstepping"
    duration = QUICK_DURATION if quick else CHATTER_DURATION
    lines = ["| observer | FTFISM TV(tau) X, Y, N | backstepping TV(tau) X, Y, N | ratio X, Y, N |", "|---|---|---|---|"]
    for observer in ("ftdo", "ftdo_oracle"):
        tv = {c: Simulation(compare.variant(_load(name, False), c, observer)).run(duration).total_variation[0, 0]
              for c in ("ftfism", "backstepping")}
        ratio = tv["ftfism"] / tv["backstepping"]
        lines.append(f"| {observer} | " + " | ".join(", ".join(_g(x) for x in v)
                                                  for v in (tv["ftfism"], tv["backstepping"], ratio)) + " |")
    command = (f"usv-mj compare {name} --controllers ftfism,backstepping --observers ftdo,ftdo_oracle "
               f"--out {out / 'chattering'} --duration {duration:g}")
    text = (f"Over {duration:g} s, summed over every 1 ms control period in the loop (not over log samples); "
            "the same numbers are the `TV(tau)` column of that command's `comparison.md`.\n\n")
    return "Chattering at the control rate (T_D1, d_leader)", f"`{command}`", text + "\n".join(lines)


def _formation_rows(summaries: dict) -> list[str]:
    lines = ["| scenario | status | settling usv1 / usv2 [s] | final error usv1 / usv2 [m] | collisions | "
             "min separation [m] | top speed usv0 / usv1 / usv2 [m/s] | peak abs(tau) [N] |",
             "|---|---|---|---|---|---|---|---|"]
    for name, s in summaries.items():
        f = s["followers"]
        lines.append(f"| {name} | {s['status']} | " + " / ".join(_g(f[v]['formation_settling_time']) for v in f)
                     + " | " + " / ".join(_g(f[v]['formation_final_error']) for v in f)
                     + f" | {len(s['collisions'])} | {_g(s['min_separation'])} | "
                     + " / ".join(_g(x) for x in s["top_speed"]) + f" | {_g(s['peak_tau'].max())} |")
    return lines


def formation_section(out: Path, quick: bool):
    """Figs. 13-15: the paper's triangle without a force limit, and saturated with and without anti-windup."""
    from usv_mj import figures, run
    from usv_mj.reproduction import formation_summary
    summaries, commands = {}, []
    for name in FORMATIONS:
        folder = out / name
        folder.mkdir(parents=True, exist_ok=True)
        result, report = run.simulate(_load(name, quick), folder)
        summaries[name] = formation_summary(result)
        figures.paper_figures({name: result.arrays}, folder, names=result.simulation.names)
        commands.append(_cmd(f"usv-mj run {name} --out {folder} --figures", quick))
    body = "\n".join(_formation_rows(summaries))
    figs = ", ".join(f"[{fig}]({FORMATIONS[0]}/{fig}.png)" for fig in
                     ("fleet_track", "fleet_position", "fleet_velocity"))
    body += f"\n\nFigs. 13 (tracks), 14 (every vessel's position) and 15 (every vessel's velocity): {figs}."
    return "Formation (Figs. 13-15)", "; ".join(commands), body


def far_start_section(out: Path, quick: bool):
    """Issue 12 item 2: ftdo + ftfism from eta0 = [100, -60, 0], no disturbance."""
    from usv_mj import run
    from usv_mj.reproduction import far_start_text, tracking_summary
    from usv_mj.scenario import load
    path = out / "far_start.toml"
    path.write_text(far_start_text(duration=QUICK_DURATION if quick else 25.0), encoding="utf-8")
    folder = out / "far_start"
    folder.mkdir(parents=True, exist_ok=True)
    result, report = run.simulate(load(path), folder)
    s = tracking_summary(result)
    lines = [f"status {s['status']}; |p - p_d| at 0 s {_g(s['error0'])} m"
             + "".join(f"; at {t:g} s {_g(e)} m" for t, e in s["error_at"].items() if np.isfinite(e))
             + f"; top speed {_g(s['top_speed'][0])} m/s at {s['top_speed_time']:g} s; peak abs(tau) "
             + ", ".join(_g(x) for x in s["peak_tau"][0]) + " (X [N], Y [N], N [N m], 100 Hz log).", "",
             "| envelope excursion | t [s] | value | envelope |", "|---|---|---|---|"]
    lines += [f"| {e['vessel']} {e['quantity']} | {e['t']:g} | {_g(e['value'])} {e['unit']} | {_g(e['envelope'])} {e['unit']} |"
              for e in report["envelope_excursions"]]
    return "Far start (eta0 = [100, -60, 0])", f"`usv-mj run {path} --out {folder}`", "\n".join(lines)


def table4_section(out: Path, quick: bool):
    """Table 4 needs 80 s runs; under --quick it is skipped (said so)."""
    name = "paper_fig03_06_observer"
    observers = ("none", "ftdo", "ftdo_paper", "eso", "ftdo_oracle")
    folder = out / "table4"
    command = f"`usv-mj compare {name} --controllers ftfism --observers {','.join(observers)} --out {folder}`"
    if quick:
        return "Table 4 (observer on, off)", command, f"skipped under --quick (Table 4's rows reach 80 s)."
    body = _comparison(name, folder, False, ("ftfism",), observers)
    return "Table 4 (observer on, off)", command, body


SECTIONS = (bounds_section,
            comparison_section("paper_fig07_09_backstepping", "Figs. 7-9 (T_D1, d_leader): every law with each observer"),
            comparison_section("paper_fig10_12_tsm", "Figs. 10-12 (T_D2, d_leader): every law with each observer"),
            chattering_section, formation_section, far_start_section, table4_section)


def reproduce(out_dir, *, quick: bool = False, progress=None) -> Path:
    """Run every section into ``out_dir``; write and return ``out_dir/REPRODUCTION.md``.
    ``progress(title)`` is called before each section."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    parts = ["# Reproduction of Li et al. (2023), regenerated by `usv-mj reproduce"
             + (" --quick" if quick else "") + "`", ""]
    if quick:
        parts += [f"**--quick: every simulation runs {QUICK_DURATION:g} s; the numbers are not the paper's.**", ""]
    for section in SECTIONS:
        if progress is not None:
            progress(getattr(section, "__name__", "section"))
        title, command, body = section(out, quick)
        parts += [f"## {title}", "", f"Command: {command}", "", body, ""]
    path = out / "REPRODUCTION.md"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
