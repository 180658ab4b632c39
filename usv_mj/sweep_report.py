"""``usv-mj sweep-report DIR``: DIR/report.md (and report.html) from a sweep's results.csv.

Per controller x observer: success rates (ok / diverged / stopped / error), box plots of the RMS position
error after ``settle_after``, the settling time, the peak thrust and the control energy (a run of
a fleet counts its worst vessel), and the worst runs, each with the one command that reruns it.
"""
from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from usv_mj.sweep import RESULTS_NAME, read_results

# (figure file, title, metric suffix(es) per vessel, unit); a fleet's run counts its worst vessel.
PLOTS = (("report_rms.png", "RMS position error after settle_after", ("rms_position_error",), "m"),
         ("report_settling.png", "settling time to 0.05 m", ("settling_time",), "s"),
         ("report_peak_thrust.png", "peak thrust, the larger of X and Y", ("peak_tau_X", "peak_tau_Y"), "N"),
         ("report_energy.png", "control energy", ("control_energy",), "N^2 s"))


def _float(cell: str) -> float:
    try:
        return float(cell) if cell != "" else math.nan
    except ValueError:
        return math.nan


def worst_vessel(row: dict, header: list[str], suffixes: tuple[str, ...]) -> float:
    """max over vessels (and over ``suffixes``) of a per-vessel metric; NaN if none is set."""
    values = [_float(row[c]) for c in header if any(c.endswith("." + s) for s in suffixes)]
    values = [v for v in values if not math.isnan(v)]
    return max(values) if values else math.nan


def group(rows: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for row in sorted(rows, key=lambda r: r["run_id"]):
        out.setdefault(f"{row['controller']} + {row['observer']}", []).append(row)
    return out


def _box_plot(path: Path, groups: dict, header, title, suffixes, unit) -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    labels, data = [], []
    for label, rows in groups.items():
        values = [worst_vessel(r, header, suffixes) for r in rows if r["status"] == "ok"]
        labels.append(label)
        data.append([v for v in values if not math.isnan(v)])
    fig, ax = plt.subplots(figsize=(max(5.0, 1.4 * len(labels)), 3.6))
    shown = [d if d else [np.nan] for d in data]
    ax.boxplot(shown, showfliers=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, rotation=20, ha="right")
    ax.set_ylabel(f"{title} [{unit}]")
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return sum(len(d) for d in data)


def _stats(values: list[float]) -> str:
    v = np.array([x for x in values if not math.isnan(x)])
    if v.size == 0:
        return "–"
    return f"{np.median(v):.4g} [{np.percentile(v, 5):.4g}, {np.percentile(v, 95):.4g}]"


def _table(groups, header) -> list[str]:
    lines = ["| controller + observer | runs | ok | diverged | stopped | error | never settled | "
             + " | ".join(f"{p[1]} median [p5, p95] [{p[3]}]" for p in PLOTS) + " |",
             "|---|---|---|---|---|---|---|" + "---|" * len(PLOTS)]
    for label, rows in groups.items():
        n = len(rows)
        count = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "stopped", "error")}
        ok = [r for r in rows if r["status"] == "ok"]
        never = sum(math.isnan(worst_vessel(r, header, ("settling_time",))) for r in ok)
        cells = [_stats([worst_vessel(r, header, p[2]) for r in ok]) for p in PLOTS]
        lines.append(f"| {label} | {n} | {count['ok']} ({100 * count['ok'] / n:.0f} %) | {count['diverged']} | "
                     f"{count['stopped']} | {count['error']} | {never} | " + " | ".join(cells) + " |")
    return lines


def _worst(groups, header, k: int) -> list[str]:
    lines = ["| run | seed | status | worst RMS error [m] | diverged at [s] / error | rerun alone |",
             "|---|---|---|---|---|---|"]
    for rows in groups.values():
        failed = [r for r in rows if r["status"] != "ok"]
        ok = sorted((r for r in rows if r["status"] == "ok"),
                    key=lambda r: -np.nan_to_num(worst_vessel(r, header, ("rms_position_error",)), nan=np.inf))
        for r in (failed + ok)[:k]:
            why = r["diverged_at"] or r["error"].replace("|", "/")[:80]
            rms = worst_vessel(r, header, ("rms_position_error",))
            rms = "–" if math.isnan(rms) else f"{rms:.4g}"
            lines.append(f"| {r['run_id']} | {r['seed']} | {r['status']} | {rms} | {why} | `{r['command']}` |")
    return lines


def write_report(out_dir: Path, *, worst: int = 5, with_html: bool = False) -> Path:
    """Write ``out_dir/report.md`` (+ the four box plots, + report.html); returns report.md's path."""
    header, rows = read_results(out_dir / RESULTS_NAME)
    groups = group(rows)
    lines = [f"# Sweep report: {out_dir}", "",
             f"{len(rows)} runs from `{RESULTS_NAME}`; a fleet's run counts its worst vessel; box plots and "
             "statistics over the runs with status ok.", "", "## Success rates and statistics", "",
             *_table(groups, header), "", "## Distributions", ""]
    for name, title, suffixes, unit in PLOTS:
        count = _box_plot(out_dir / name, groups, header, title, suffixes, unit)
        lines += [f"![{title}]({name})", "", f"*{title} [{unit}], {count} runs.*", ""]
    lines += [f"## Worst runs (failed first, then the largest RMS error; up to {worst} per combination)", "",
              *_worst(groups, header, worst), ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    if with_html:
        (out_dir / "report.html").write_text(_html(lines))
    return path


def _html(lines: list[str]) -> str:
    """A plain HTML rendering of the report's markdown (tables, images, headings, paragraphs)."""
    out = ["<!doctype html><meta charset='utf-8'><title>sweep report</title>",
           "<style>table{border-collapse:collapse}td{border:1px solid #ccc;padding:2px 6px}</style>"]
    in_table = False
    for line in lines:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if set("".join(cells)) <= {"-"}:
                continue
            out.append(("<table>" if not in_table else "") + "<tr>" +
                       "".join(f"<td>{html.escape(c).replace('`', '')}</td>" for c in cells) + "</tr>")
            in_table = True
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.startswith("!["):
            out.append(f"<img src='{html.escape(line[line.index('(') + 1:-1])}'>")
        elif line:
            out.append(f"<p>{html.escape(line)}</p>")
    return "\n".join(out + (["</table>"] if in_table else []))
