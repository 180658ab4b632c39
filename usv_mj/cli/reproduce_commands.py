"""``usv-mj reproduce``: the whole reproduction of the paper into one folder (usv_mj.reproduction.report)."""
from __future__ import annotations

import sys

from usv_mj.cli.common import prepare_out


def add_subcommands(subparsers) -> None:
    """Register ``reproduce`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("reproduce", help="regenerate every table, figure and number about the paper: DIR/REPRODUCTION.md")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quick", action="store_true", help="every simulation 2 s (structure only; not the paper's numbers)")
    p.add_argument("--force", action="store_true", help="overwrite DIR/REPRODUCTION.md and the runs")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=main)


def main(args) -> int:
    from usv_mj.reproduction.report import reproduce
    out = prepare_out(args.out, ["REPRODUCTION.md"], args.force)
    say = None if args.quiet else (lambda name: print(f"usv-mj reproduce: {name}", file=sys.stderr))
    print(f"wrote {reproduce(out, quick=args.quick, progress=say)}")
    return 0
