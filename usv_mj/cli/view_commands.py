"""``usv-mj view``: a scenario simulated live in MuJoCo's interactive viewer (needs a display)."""
from __future__ import annotations

import time

from usv_mj.cli.common import UsageError, load

_MAX_LAG_S = 0.5  # s behind wall-clock pacing before the clock is re-anchored


def add_subcommands(subparsers) -> None:
    """Register ``view`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("view", help="simulate a scenario live in MuJoCo's viewer (needs a display)")
    p.add_argument("scenario", help="a scenario file, or the name of a bundled scenario")
    p.add_argument("--duration", type=float, default=None, help="override simulation.duration [s]")
    p.add_argument("--seed", type=int, default=None, help="override simulation.seed")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall-clock second (default 1)")
    p.set_defaults(func=cmd_view)


def cmd_view(args) -> int:
    from usv_mj.rendering import backend
    if not backend.has_display():
        raise UsageError("view needs a display (DISPLAY is not set); for a video without one use "
                         "usv-mj run SCENARIO --out DIR --video")
    if not args.speed > 0:
        raise UsageError(f"--speed {args.speed!r}: expected a number > 0")
    scenario = load(args.scenario, args.duration, args.seed)
    import mujoco.viewer

    from usv_mj.sim import Simulation
    sim = Simulation(scenario)
    with mujoco.viewer.launch_passive(sim.model, sim.data) as viewer:
        clock = []  # wall time of sim time 0: set at the first log instant, re-anchored when behind

        def pace(t: float, duration: float) -> None:  # called at every log instant
            if not viewer.is_running():
                raise KeyboardInterrupt
            viewer.sync()
            if not clock:
                clock.append(time.perf_counter() - t / args.speed)
            ahead = t / args.speed - (time.perf_counter() - clock[0])
            if ahead > 0:
                time.sleep(ahead)
            elif ahead < -_MAX_LAG_S:  # fell behind (a JIT compile, a slow machine): no catch-up burst
                clock[0] -= ahead

        try:
            result = sim.run(progress=pace)
        except KeyboardInterrupt:
            result = None
    if result is not None:
        print(f"view: {scenario.name} ran {result.arrays['t'][-1]:.1f} s, status {result.status}")
    return 0
