"""``usv-mj live`` and ``usv-mj run --live``: a run served to Foxglove over WebSocket (127.0.0.1)
as it simulates; ``live`` logs nothing, ``run --live`` serves what it logs."""
from __future__ import annotations

import sys
from contextlib import contextmanager

from usv_mj.cli.common import UsageError, load

DEFAULT_PORT = 8765


def add_subcommands(subparsers) -> None:
    """Register ``live`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("live", help="simulate and serve the run to Foxglove (ws://127.0.0.1:PORT), "
                                           "no log (usv-mj run --live also logs)")
    p.add_argument("scenario", help="a scenario file, or the name of a bundled scenario")
    p.add_argument("--duration", type=float, default=None, help="override simulation.duration [s]")
    p.add_argument("--seed", type=int, default=None, help="override simulation.seed")
    serve_options(p, live_flag=False)
    p.set_defaults(func=cmd_live, live=True)


def serve_options(p, *, live_flag: bool = True) -> None:
    """``--live`` (for ``run``), ``--port``, ``--realtime``, ``--wait-for-client``."""
    if live_flag:
        p.add_argument("--live", action="store_true",
                       help="also serve the run to Foxglove over WebSocket on 127.0.0.1 while it simulates")
    p.add_argument("--port", type=int, default=None,
                   help=f"TCP port on 127.0.0.1 (default {DEFAULT_PORT}; 0: a free one, printed)")
    p.add_argument("--realtime", action="store_true", help="pace the simulation at wall-clock speed")
    p.add_argument("--wait-for-client", action="store_true",
                   help="print the URL after the first instant, hold the run there until a client "
                        "subscribes to a state channel, and keep serving after the run until it disconnects")


def check_options(args) -> None:
    """Refuse ``--port``/``--realtime``/``--wait-for-client`` without ``--live``, a bad port, a missing SDK."""
    if not args.live:
        given = [o for o, v in (("--port", args.port is not None), ("--realtime", args.realtime),
                                ("--wait-for-client", args.wait_for_client)) if v]
        if given:
            raise UsageError(f"{given[0]} needs --live")
        return
    if args.port is not None and not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: expected 0..65535")
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise UsageError("--live needs the foxglove-sdk package: pip install 'usv-mj[live]'") from None


@contextmanager
def serving(args, scenario, progress=None):
    """With ``--live``: ``(publisher, progress)``, the server started (its URL printed on stdout)
    and ``progress`` paced by ``--realtime``; without: ``(None, progress)``."""
    if not args.live:
        yield None, progress
        return
    from usv_mj.recording.live import LivePublisher, Pacer
    port = DEFAULT_PORT if args.port is None else args.port

    def announce(bound: int) -> None:
        waiting = " (waiting for a client)" if args.wait_for_client else ""
        print(f"live: serving {scenario.name} on ws://127.0.0.1:{bound}{waiting}", flush=True)

    # --wait-for-client: the URL once the first instant's channels all exist (a client that connects
    # then is told of them all at once); else at once, so that a client can connect before the run.
    ready = announce if args.wait_for_client else None
    try:
        publisher = LivePublisher(scenario.vessel_names, port=port, wait_for_client=args.wait_for_client,
                                  ready=ready)
    except RuntimeError as exc:  # the port is taken
        raise UsageError(f"--port {port}: cannot serve: {exc}") from None
    pace = Pacer() if args.realtime else None

    def paced(t: float, duration: float) -> None:
        if pace is not None:
            pace(t, duration)
        if progress is not None:
            progress(t, duration)

    with publisher:
        if ready is None:
            announce(publisher.port)
        yield publisher, paced


def cmd_live(args) -> int:
    check_options(args)
    scenario = load(args.scenario, args.duration, args.seed)
    from usv_mj import run as runs
    from usv_mj.guidance import reference_tracks
    from usv_mj.sim import Simulation
    sim = Simulation(scenario)
    with serving(args, scenario) as (publisher, pace):
        publisher.write_scene(0.0, hulls={v.name: runs.hull_dimensions(v) for v in scenario.vessels},
                              references=reference_tracks(sim.references, sim.names, scenario.simulation.duration),
                              obstacles=[runs.obstacle_table(o) for o in scenario.obstacles])
        from usv_mj.recording import sea
        result = sim.run(recorder=sea.log_sea(publisher, sim), progress=pace)  # + /sea/... with waves
    print(f"live: {scenario.name} ran {result.arrays['t'][-1]:.1f} s, status {result.status}", file=sys.stderr)
    return 0
