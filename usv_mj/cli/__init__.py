"""usv-mj: run, compare, bound, inspect, plot, replay, recover and export runs.

Bad input prints one line (file, key, value, expectation) and exits 2; outputs already in the
output folder are never overwritten without ``--force``.
"""
from __future__ import annotations

import argparse
import sys

from usv_mj.cli.common import EXIT_DIVERGED, EXIT_USAGE, UsageError

__all__ = ["main", "UsageError", "EXIT_USAGE", "EXIT_DIVERGED"]


def _terminate(signum, frame):
    # SIGTERM becomes SystemExit, so every `with Recorder(...)` finishes its log on the way out.
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    import signal
    signal.signal(signal.SIGTERM, _terminate)
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.func(args) or 0
    except UsageError as exc:
        print(f"usv-mj: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("usv-mj: interrupted; the log written so far is kept", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `usv-mj info run.mcap | head`
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _parser() -> argparse.ArgumentParser:
    from usv_mj.cli import (catalog_commands, commands, common, export_commands, live_commands, logs,
                            sweep_commands, view_commands)
    p = argparse.ArgumentParser(prog="usv-mj", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(metavar="COMMAND")

    run = sub.add_parser("run", help="run a scenario: DIR/run.mcap, DIR/metrics.json (and video, figures)")
    run.add_argument("scenario", help="a scenario file, or the name of a bundled scenario")
    common.run_options(run)
    run.add_argument("--video", action="store_true", help="also render DIR/video.mp4 offscreen")
    run.add_argument("--figures", action="store_true", help="also draw the paper-style figures into DIR")
    run.set_defaults(func=commands.cmd_run)

    cmp = sub.add_parser("compare", help="run controller x observer combinations under identical conditions")
    cmp.add_argument("scenario")
    cmp.add_argument("--controllers", default="ftfism,backstepping,tsm")
    cmp.add_argument("--observers", default=None, help="comma list; default: the scenario's own")
    common.run_options(cmp)
    cmp.set_defaults(func=commands.cmd_compare)

    bounds = sub.add_parser("bounds", help="theoretical fixed-time bounds beside measured settling times")
    bounds.add_argument("scenario")
    bounds.set_defaults(func=commands.cmd_bounds)

    info = sub.add_parser("info", help="summarize an MCAP log")
    info.add_argument("log")
    info.set_defaults(func=logs.cmd_info)

    plot = sub.add_parser("plot", help="draw the figures from any log")
    plot.add_argument("log")
    plot.add_argument("--out", required=True)
    plot.set_defaults(func=logs.cmd_plot)

    replay = sub.add_parser("replay", help="render a video from a log without re-simulating")
    replay.add_argument("log")
    replay.add_argument("--video", required=True)
    common.video_options(replay)
    replay.set_defaults(func=logs.cmd_replay)

    rec = sub.add_parser("recover", help="rewrite a truncated log (e.g. a killed run) into a valid one")
    rec.add_argument("log")
    rec.add_argument("--out", required=True)
    rec.set_defaults(func=logs.cmd_recover)

    sweep_commands.add_subcommands(sub)
    export_commands.add_subcommands(sub)
    catalog_commands.add_subcommands(sub)
    view_commands.add_subcommands(sub)
    live_commands.add_subcommands(sub)
    return p


def _version() -> str:
    """The installed distribution's version (the package's own when run from a source tree)."""
    from importlib import metadata
    try:
        return metadata.version("usv-mj")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


