"""``usv-mj view``: a scenario simulated live in MuJoCo's interactive viewer (needs a display)."""
from __future__ import annotations

import time
from contextlib import contextmanager

from usv_mj.cli.common import UsageError, load


def add_subcommands(subparsers) -> None:
    """Register ``view`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("view", help="simulate a scenario live in MuJoCo's viewer (needs a display)")
    p.add_argument("scenario", help="a scenario file, or the name of a bundled scenario")
    p.add_argument("--duration", type=float, default=None, help="override simulation.duration [s]")
    p.add_argument("--seed", type=int, default=None, help="override simulation.seed")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall-clock second (default 1)")
    p.add_argument("--keep-open", action="store_true",
                   help="after the run, keep the window open until it is closed (or Ctrl-C)")
    p.set_defaults(func=cmd_view)


@contextmanager
def passive_viewer(model, data, *, follow: str | None = None, distance: float = 10.0):
    """MuJoCo's passive viewer, closed on the way out and waited for (:mod:`usv_mj.rendering.viewer`:
    why). ``follow``: a body the camera tracks, from ``distance`` [m] and 30 deg above the horizon.
    The right-hand panel (joint and actuator sliders the simulation would overwrite) is hidden."""
    import mujoco

    from usv_mj.rendering import viewer as passive
    viewer, threads = passive.open_passive(model, data, show_right_ui=False)
    try:
        if follow is not None:
            with viewer.lock():
                viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
                viewer.cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, follow)
                viewer.cam.distance, viewer.cam.elevation, viewer.cam.azimuth = distance, -30.0, 135.0
        yield viewer
    finally:
        passive.close(viewer, threads)


def cmd_view(args) -> int:
    from usv_mj.rendering import backend
    if not backend.has_display():
        raise UsageError("view needs a display (DISPLAY is not set); for a video without one use "
                         "usv-mj run SCENARIO --out DIR --video")
    if not args.speed > 0:
        raise UsageError(f"--speed {args.speed!r}: expected a number > 0")
    scenario = load(args.scenario, args.duration, args.seed)
    from usv_mj.recording.live import Pacer
    from usv_mj.sim import Simulation
    sim = Simulation(scenario)
    pacer = Pacer(args.speed)
    length = scenario.vessels[0].definition.geometry.length
    with passive_viewer(sim.model, sim.data, follow=sim.names[0], distance=6.0 * length) as viewer:
        def pace(t: float, duration: float) -> None:  # called at every log instant
            if not viewer.is_running():
                raise KeyboardInterrupt
            viewer.sync()
            pacer(t, duration)

        try:
            result = sim.run(progress=pace)
        except KeyboardInterrupt:  # the window was closed, or Ctrl-C
            result = None
        if result is not None:
            print(f"view: {scenario.name} ran {result.arrays['t'][-1]:.1f} s, status {result.status}", flush=True)
            if args.keep_open:
                _wait_closed(viewer)
    return 0


def _wait_closed(viewer) -> None:
    try:
        while viewer.is_running():
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
