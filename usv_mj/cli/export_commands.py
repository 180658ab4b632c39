"""``usv-mj export``: a log in another ecosystem's format (``--ros2``: a ROS 2 bag)."""
from __future__ import annotations

from pathlib import Path

from usv_mj.cli.common import UsageError, existing_log

_MCAP_MAGIC = b"\x89MCAP0\r\n"


def add_subcommands(subparsers) -> None:
    """Register ``export`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("export", help="write a log in another format (--ros2: a ROS 2 MCAP bag)")
    p.add_argument("log", help="a usv-mj run.mcap")
    p.add_argument("--ros2", action="store_true", required=True,
                   help="ROS 2 bag: /tf, /<vessel>/odom, /<vessel>/tau, /scene with ros2msg schemas (CDR)")
    p.add_argument("--out", required=True, help="the bag to write (OUT.mcap)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_export)


def mcap_log(path: str) -> Path:
    """``path`` as an existing MCAP file, else a UsageError naming it."""
    log = existing_log(path)
    with open(log, "rb") as f:
        if f.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
            raise UsageError(f"{path}: not an MCAP file (no MCAP magic at its start)")
    return log


def cmd_export(args) -> int:
    from usv_mj.recording import ros2
    log = mcap_log(args.log)
    out = Path(args.out)
    if out.suffix != ".mcap":
        raise UsageError(f"--out {out}: expected a file name ending in .mcap")
    if out.resolve() == log.resolve():
        raise UsageError(f"--out {out}: is the input log; choose another name")
    if out.exists() and not args.force:
        raise UsageError(f"--out {out}: already exists; use --force to overwrite")
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        counts = ros2.export(log, out)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {out}: {sum(counts.values())} messages on {len(counts)} topics (ROS 2, cdr)")
    return 0
