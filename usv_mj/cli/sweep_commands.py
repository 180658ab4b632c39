"""``usv-mj sweep`` and ``usv-mj sweep-report``: Monte-Carlo sweeps (usv_mj.sweep) from the command line."""
from __future__ import annotations

import os
from pathlib import Path

from usv_mj.cli.common import UsageError


def add_subcommands(subparsers) -> None:
    """Register ``sweep`` and ``sweep-report`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("sweep", help="Monte-Carlo sweep: seeded variations x controllers x observers")
    p.add_argument("sweep", help="a sweep file, or a scenario with a [sweep] table")
    p.add_argument("--out", required=True, help="output folder: results.csv, sweep.json, logs/")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="parallel workers (default: the CPU count; 0 = run in this process)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool on this machine (default); ray: a Ray cluster (--address)")
    p.add_argument("--address", default=None, help="Ray cluster: 'auto' on a node, ray://host:10001 from outside")
    p.add_argument("--resume", action="store_true", help="complete an interrupted sweep in --out")
    p.add_argument("--keep-logs", action="store_true", help="write DIR/logs/<run_id>.mcap for every run")
    p.add_argument("--seed", type=int, default=None, help="run only the sample with this seed (a row's seed)")
    p.add_argument("--controller", default=None, help="only this controller of the grid")
    p.add_argument("--observer", default=None, help="only this observer of the grid")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main_sweep)
    r = subparsers.add_parser("sweep-report", help="report.md with box plots, success rates and worst seeds")
    r.add_argument("dir", help="a sweep's output folder")
    r.add_argument("--worst", type=int, default=5, help="worst runs listed per controller x observer")
    r.add_argument("--html", action="store_true", help="also write report.html")
    r.set_defaults(func=main_report)


def main_sweep(args) -> int:
    if args.workers < 0:
        raise UsageError(f"--workers {args.workers}: expected an integer >= 0")
    if args.backend == "ray" and args.workers == 0:
        raise UsageError("--workers 0 runs in this process: use --backend local")
    if args.address and args.backend != "ray":
        raise UsageError("--address needs --backend ray")
    from usv_mj.scenario import ScenarioError
    from usv_mj.sweep import load_sweep, plan, run_sweep
    try:
        spec = load_sweep(args.sweep)
        items = plan(spec, seed=args.seed, controller=args.controller, observer=args.observer)
        summary = run_sweep(spec, Path(args.out), items=items, workers=args.workers, backend=args.backend,
                            address=args.address, resume=args.resume, keep_logs=args.keep_logs,
                            quiet=args.quiet, out_label=args.out)
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    c = summary.counts
    rate = summary.done / summary.elapsed if summary.elapsed > 0 else float("nan")
    print(f"wrote {summary.results}: {summary.done} runs in {summary.elapsed:.1f} s ({rate:.2f} runs/s; "
          f"ok {c['ok']}, diverged {c['diverged']}, error {c['error']}"
          + (f"; {summary.skipped} already done" if summary.skipped else "") + ")")
    return 0


def main_report(args) -> int:
    from usv_mj import sweep_report
    from usv_mj.sweep import RESULTS_NAME
    out = Path(args.dir)
    if not (out / RESULTS_NAME).is_file():
        raise UsageError(f"{out}: no {RESULTS_NAME} (run usv-mj sweep SWEEP --out {out} first)")
    path = sweep_report.write_report(out, worst=args.worst, with_html=args.html)
    print(f"wrote {path}")
    return 0
