"""usv-mj: run, compare, bound, inspect, plot, replay, recover and export runs.

Bad input prints one line (file, key, value, expectation) and exits 2; outputs already in the
output folder are never overwritten without ``--force``.
"""
from __future__ import annotations

import argparse
import sys

from usv_mj.cli.common import EXIT_DIVERGED, EXIT_MUJOCO, EXIT_USAGE, Interrupted, UsageError, os_error_line

__all__ = ["main", "UsageError", "EXIT_USAGE", "EXIT_DIVERGED"]


_SIGNALLED: list[int] = []


def _on_signal(signum, frame):
    # The first SIGINT/SIGTERM stops the command (SIGTERM as SystemExit(143), so every
    # `with Recorder(...)` finishes its log on the way out); later ones are ignored, so
    # nothing can interrupt the finishing of a log.
    import signal
    if _SIGNALLED:
        return
    _SIGNALLED.append(signum)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """The ``usv-mj`` command; without ``argv`` (the command line's own process) also the
    process's start and end of :mod:`usv_mj.cli.startup` (the garbage collector)."""
    import signal
    import threading

    from usv_mj.cli import startup
    if argv is None:
        startup.begin()
    old = {}
    if threading.current_thread() is threading.main_thread():
        _SIGNALLED.clear()
        old = {s: signal.signal(s, _on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return _main(argv)
    finally:
        from usv_mj.cli.common import release_locks
        release_locks()
        for signum, handler in old.items():
            # After a signal, later ones are ignored until exit (SIG_IGN, which the interpreter's
            # finalization keeps: a Python handler would be reset to the default, fatal action).
            signal.signal(signum, signal.SIG_IGN if _SIGNALLED else handler)
        if argv is None:
            startup.end()


def _main(argv) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "imports_first", False):  # the command imports nothing heavy before its work
        from usv_mj.cli import startup
        startup.imports_done()
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    import warnings
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            code = _dispatch(args)
        if code != EXIT_USAGE:  # a refused input's one line says it all: its warnings are noise
            for w in caught:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        return code
    except BrokenPipeError:  # e.g. `usv-mj info run.mcap | head`
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _dispatch(args) -> int:
    """Run the command; every failure a user can cause becomes one line on stderr."""
    try:
        return args.func(args) or 0
    except UsageError as exc:
        return _error(str(exc), EXIT_USAGE)
    except Interrupted as exc:
        return _error(str(exc), exc.code, prefix="usv-mj: ")
    except KeyboardInterrupt:
        return _error("interrupted by SIGINT", 130, prefix="usv-mj: ")
    except SystemExit as exc:
        if exc.code == 143:
            return _error("terminated by SIGTERM", 143, prefix="usv-mj: ")
        raise
    except ValueError as exc:
        if not _is_log_error(exc):
            raise
        return _error(f"{getattr(args, 'log', '')}: not a usable usv-mj log: {exc}", EXIT_USAGE)
    except BrokenPipeError:
        raise
    except OSError as exc:
        return _error(os_error_line(exc), EXIT_USAGE)
    except MemoryError:
        return _error("out of memory (the scenario or log is too large for this machine)", EXIT_USAGE)
    except Exception as exc:
        if not _is_mujoco_fatal(exc):
            raise
        return _error(f"MuJoCo: {exc}", EXIT_MUJOCO)


def _is_mujoco_fatal(exc: BaseException) -> bool:
    """Whether ``exc`` is MuJoCo's fatal error (``mujoco.FatalError``: e.g. its arena overflowed in a
    step through the bindings; in compiled code usv_mj/mujoco_messages.py ends the run the same way)."""
    mujoco = sys.modules.get("mujoco")
    return mujoco is not None and isinstance(exc, mujoco.FatalError)


def _is_log_error(exc: BaseException) -> bool:
    """Whether ``exc`` is a :class:`usv_mj.recording.LogError`, without importing the reader (its
    mcap and zstandard imports) on paths that never read a log: only the reader raises one."""
    reader = sys.modules.get("usv_mj.recording.reader")
    return reader is not None and isinstance(exc, reader.LogError)


def _error(message: str, code: int, prefix: str = "usv-mj: error: ") -> int:
    line = "; ".join(part.strip() for part in message.splitlines() if part.strip())
    print(prefix + line, file=sys.stderr)
    return code


_SCENARIO_HELP = "a scenario file, or the name of a bundled scenario"
_LOG_HELP = "a usv-mj log (run.mcap)"


def _parser() -> argparse.ArgumentParser:
    from usv_mj.cli import (catalog_commands, commands, common, export_commands, live_commands, logs,
                            reproduce_commands, sweep_commands, trials_commands, view_commands)
    p = argparse.ArgumentParser(prog="usv-mj", description=__doc__.splitlines()[0])
    p.add_argument("--version", action=_VersionAction, nargs=0, help="show program's version number and exit")
    sub = p.add_subparsers(metavar="COMMAND")

    run = sub.add_parser("run", help="run a scenario: DIR/run.mcap, DIR/metrics.json (and video, figures)")
    run.add_argument("scenario", help="a scenario file, or the name of a bundled scenario")
    common.run_options(run)
    run.add_argument("--video", action="store_true", help="also render DIR/video.mp4 offscreen")
    common.video_options(run)
    run.add_argument("--figures", action="store_true", help="also draw the paper-style figures into DIR")
    live_commands.serve_options(run)
    run.set_defaults(func=commands.cmd_run, imports_first=True)  # cmd_run calls startup.imports_done()

    cmp = sub.add_parser("compare", help="run controller x observer combinations under identical conditions")
    cmp.add_argument("scenario", help=_SCENARIO_HELP)
    cmp.add_argument("--controllers", default="ftfism,backstepping,tsm",
                     help="comma list of controller kinds (default ftfism,backstepping,tsm)")
    cmp.add_argument("--observers", default=None, help="comma list; default: the scenario's own")
    common.run_options(cmp)
    cmp.set_defaults(func=commands.cmd_compare)

    bounds = sub.add_parser("bounds", help="theoretical fixed-time bounds beside measured settling times")
    bounds.add_argument("scenario", help=_SCENARIO_HELP)
    bounds.set_defaults(func=commands.cmd_bounds)

    info = sub.add_parser("info", help="summarize an MCAP log")
    info.add_argument("log", help=_LOG_HELP)
    info.set_defaults(func=logs.cmd_info)

    plot = sub.add_parser("plot", help="draw the figures from any log")
    plot.add_argument("log", help=_LOG_HELP)
    plot.add_argument("--out", required=True, help="folder for the figures")
    plot.add_argument("--force", action="store_true", help="overwrite figures already in --out")
    plot.set_defaults(func=logs.cmd_plot)

    replay = sub.add_parser("replay", help="render a video from a log without re-simulating")
    replay.add_argument("log", help=_LOG_HELP)
    replay.add_argument("--video", required=True, help="the MP4 file to write")
    replay.add_argument("--force", action="store_true", help="overwrite the video if it exists")
    common.video_options(replay)
    replay.set_defaults(func=logs.cmd_replay)

    rec = sub.add_parser("recover", help="rewrite a truncated log (e.g. a killed run) into a valid one")
    rec.add_argument("log", help="a truncated log (e.g. DIR/run.mcap.partial of a killed run)")
    rec.add_argument("--out", required=True, help="the recovered log to write (.mcap)")
    rec.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    rec.set_defaults(func=logs.cmd_recover)

    sweep_commands.add_subcommands(sub)
    reproduce_commands.add_subcommands(sub)
    trials_commands.add_subcommands(sub)
    export_commands.add_subcommands(sub)
    catalog_commands.add_subcommands(sub)
    view_commands.add_subcommands(sub)
    live_commands.add_subcommands(sub)
    return p


class _VersionAction(argparse.Action):
    """``--version``: the distribution's version looked up only when asked (``importlib.metadata``
    costs ~25 ms of CPU that ``--help`` need not pay)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog} {_version()}")
        parser.exit()


def _version() -> str:
    """The installed distribution's version (the package's own when run from a source tree)."""
    from importlib import metadata
    try:
        return metadata.version("usv-mj")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


