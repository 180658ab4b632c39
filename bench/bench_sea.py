"""What the sea channels and the displaced sea surface cost: a logged run and its video.

    python bench/bench_sea.py [--seconds 30] [--repeat 3]

1. ``station_keeping_storm`` (250 wave components) logged with ``usv_mj.run.simulate``, with and
   without the sea channels (``/sea/components`` once, ``/sea/surface`` at 2 Hz): the best of
   ``--repeat`` wall times of each, interleaved, their ratio, and the bytes the channels add.
2. The first 5 s of that log rendered at 640x480, 30 fps, top camera, with the displaced surface
   and flat (``sea=None``): render milliseconds a frame of each, and their ratio.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from usv_mj import rendering  # noqa: E402

rendering.select_backend()

from usv_mj import run  # noqa: E402
from usv_mj import scenario as scenarios  # noqa: E402
from usv_mj.recording import sea as sea_log  # noqa: E402


_SURFACES = []  # the SurfaceRecords of each run with the sea channels


def _logged(scenario, out: Path, with_sea: bool) -> float:
    keep = run.sea.log_sea

    def log_sea(recorder, sim):
        wrapped = keep(recorder, sim)
        _SURFACES.append(wrapped)
        return wrapped
    run.sea.log_sea = log_sea if with_sea else (lambda recorder, sim: recorder)
    try:
        started = time.perf_counter()
        run.simulate(scenario, out)
        return time.perf_counter() - started
    finally:
        run.sea.log_sea = keep


def _sea_bytes(log: Path) -> int:
    from mcap.reader import make_reader
    with open(log, "rb") as f:
        return sum(len(m.data) for _, _, m in make_reader(f).iter_messages(
            topics=[sea_log.COMPONENTS_TOPIC, sea_log.SURFACE_TOPIC]))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated duration [s]")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each kind (the best is kept)")
    args = parser.parse_args(argv)
    scenario = scenarios.load("station_keeping_storm").with_simulation(duration=args.seconds)
    with tempfile.TemporaryDirectory() as tmp:
        walls = {True: [], False: []}
        for i in range(args.repeat):
            for with_sea in (False, True):
                out = Path(tmp) / f"{with_sea}{i}"
                out.mkdir()
                walls[with_sea].append(_logged(scenario, out, with_sea))
        best = {k: min(v) for k, v in walls.items()}
        log, flat_log = Path(tmp) / "True0" / "run.mcap", Path(tmp) / "False0" / "run.mcap"
        print(f"logged run, {args.seconds:g} s of station_keeping_storm (best of {args.repeat}): "
              f"{best[False]:.2f} s without the sea channels, {best[True]:.2f} s with them: "
              f"x{best[True] / best[False]:.3f}")
        surfaces = min(_SURFACES, key=lambda w: w.seconds)
        print(f"  /sea/surface: {surfaces.surfaces} messages in {1e3 * surfaces.seconds:.0f} ms "
              f"({1e3 * surfaces.seconds / surfaces.surfaces:.2f} ms each), "
              f"{100 * surfaces.seconds / best[True]:.1f} % of the run's wall time")
        print(f"  the sea channels: {_sea_bytes(log) / 1e6:.2f} MB of message data; the log "
              f"{log.stat().st_size / 1e6:.2f} MB with, {flat_log.stat().st_size / 1e6:.2f} MB without")
        (Path(tmp) / "video").mkdir()
        result, _ = run.simulate(scenario.with_simulation(duration=5.0), Path(tmp) / "video")
        short = Path(tmp) / "video" / "run.mcap"
        ms = {}
        for name, sea in (("surface", sea_log.read_components(short)[0]), ("flat", None)):
            info = rendering.render_log(result.simulation.model, short, Path(tmp) / f"{name}.mp4", sea=sea,
                                        **_VIDEO)
            ms[name] = 1e3 * info["render_seconds_per_frame"]
        print(f"video 640x480 top camera ({info['frames']} frames, {info['backend']}): "
              f"{ms['surface']:.1f} ms a frame with the sea surface, {ms['flat']:.1f} ms flat: "
              f"x{ms['surface'] / ms['flat']:.2f}")


_VIDEO = {"fps": 30, "width": 640, "height": 480}

if __name__ == "__main__":
    main()
