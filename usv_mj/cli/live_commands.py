"""``usv-mj live``: simulate a scenario while serving it to Foxglove over WebSocket (127.0.0.1)."""
from __future__ import annotations

import sys
import time

from usv_mj.cli.common import UsageError, load

_MAX_LAG_S = 0.5  # s behind wall-clock pacing before the clock is re-anchored


def add_subcommands(subparsers) -> None:
    """Register ``live`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("live", help="simulate and serve the run to Foxglove (ws://127.0.0.1:PORT)")
    p.add_argument("scenario", help="a scenario file, or the name of a bundled scenario")
    p.add_argument("--port", type=int, default=8765, help="TCP port on 127.0.0.1 (default 8765; 0: a free one)")
    p.add_argument("--realtime", action="store_true", help="pace the simulation at wall-clock speed")
    p.add_argument("--duration", type=float, default=None, help="override simulation.duration [s]")
    p.add_argument("--seed", type=int, default=None, help="override simulation.seed")
    p.set_defaults(func=cmd_live)


def cmd_live(args) -> int:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: expected 0..65535")
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise UsageError("live needs the foxglove-sdk package: pip install 'usv-mj[live]'") from None
    scenario = load(args.scenario, args.duration, args.seed)
    from usv_mj import run as runs
    from usv_mj.guidance import reference_tracks
    from usv_mj.recording.live import LivePublisher
    from usv_mj.sim import Simulation
    sim = Simulation(scenario)
    try:
        publisher = LivePublisher(sim.names, port=args.port)
    except RuntimeError as exc:  # the port is taken
        raise UsageError(f"--port {args.port}: cannot serve: {exc}") from None
    with publisher:
        print(f"live: serving {scenario.name} on ws://127.0.0.1:{publisher.port}", flush=True)
        publisher.write_scene(0.0, hulls={v.name: runs.hull_dimensions(v) for v in scenario.vessels},
                              references=reference_tracks(sim.references, sim.names, scenario.simulation.duration),
                              obstacles=[runs.obstacle_table(o) for o in scenario.obstacles])
        clock = []  # wall time of sim time 0: set at the first log instant, re-anchored when behind

        def pace(t: float, duration: float) -> None:
            if not clock:
                clock.append(time.perf_counter() - t)
            ahead = t - (time.perf_counter() - clock[0])
            if not args.realtime:
                return
            if ahead > 0:
                time.sleep(ahead)
            elif ahead < -_MAX_LAG_S:  # fell behind (a JIT compile, a slow machine): no catch-up burst
                clock[0] -= ahead

        result = sim.run(recorder=publisher, progress=pace)
    print(f"live: {scenario.name} ran {result.arrays['t'][-1]:.1f} s, status {result.status}", file=sys.stderr)
    return 0
