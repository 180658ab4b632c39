"""``usv-mj trials VESSEL --out DIR``: the standard manoeuvring trials of a registered vessel."""
from __future__ import annotations

from usv_mj.cli.common import UsageError, prepare_out


def add_subcommands(subparsers) -> None:
    p = subparsers.add_parser("trials", help="manoeuvring trials of a vessel: DIR/report.md, figures, MCAP logs")
    p.add_argument("vessel", help="a registered vessel (models/<name>/)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--layout", default=None, help="thruster layout of the vessel (default: its first)")
    p.add_argument("--thrust-fraction", type=float, default=0.5,
                   help="approach surge force as a fraction of full ahead (default 0.5)")
    p.add_argument("--force", action="store_true", help="overwrite an existing report")
    p.set_defaults(func=main_trials)


def main_trials(args) -> int:
    from usv_mj import trials, trials_report, vessels
    if args.vessel not in vessels.names():
        raise UsageError(f"trials: vessel = {args.vessel!r}: expected one of {', '.join(vessels.names())}")
    definition = vessels.get(args.vessel)
    if args.layout is not None and args.layout not in definition.thrusters:
        raise UsageError(f"trials: --layout {args.layout!r}: expected one of {', '.join(definition.thrusters)}")
    if not 0 < args.thrust_fraction <= 1:
        raise UsageError(f"trials: --thrust-fraction {args.thrust_fraction!r}: expected a number in (0, 1]")
    out = prepare_out(args.out, ["report.md"], args.force)
    s = trials.setup(args.vessel, args.layout, args.thrust_fraction)
    q, runs = trials.run_all(s, out)
    path = trials_report.write_report(s, q, runs, out)
    print(path.read_text())
    print(f"wrote {path}")
    return 0
