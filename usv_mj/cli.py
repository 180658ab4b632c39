"""``usv-mj``: run, compare, bound, inspect, plot, replay and recover runs.

Bad input prints one line (file, key, value, expectation) and exits 2; outputs already in the
output folder are never overwritten without ``--force``.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

EXIT_USAGE = 2
EXIT_DIVERGED = 3


class UsageError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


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
    p = argparse.ArgumentParser(prog="usv-mj", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(metavar="COMMAND")

    run = sub.add_parser("run", help="run a scenario: DIR/run.mcap, DIR/metrics.json (and video, figures)")
    run.add_argument("scenario", help="a scenario file, or the name of a bundled scenario")
    _run_options(run)
    run.add_argument("--video", action="store_true", help="also render DIR/video.mp4 offscreen")
    run.add_argument("--figures", action="store_true", help="also draw the paper-style figures into DIR")
    run.set_defaults(func=_cmd_run)

    cmp = sub.add_parser("compare", help="run controller x observer combinations under identical conditions")
    cmp.add_argument("scenario")
    cmp.add_argument("--controllers", default="ftfism,backstepping,tsm")
    cmp.add_argument("--observers", default=None, help="comma list; default: the scenario's own")
    _run_options(cmp)
    cmp.set_defaults(func=_cmd_compare)

    bounds = sub.add_parser("bounds", help="theoretical fixed-time bounds beside measured settling times")
    bounds.add_argument("scenario")
    bounds.set_defaults(func=_cmd_bounds)

    info = sub.add_parser("info", help="summarize an MCAP log")
    info.add_argument("log")
    info.set_defaults(func=_cmd_info)

    plot = sub.add_parser("plot", help="draw the figures from any log")
    plot.add_argument("log")
    plot.add_argument("--out", required=True)
    plot.set_defaults(func=_cmd_plot)

    replay = sub.add_parser("replay", help="render a video from a log without re-simulating")
    replay.add_argument("log")
    replay.add_argument("--video", required=True)
    _video_options(replay)
    replay.set_defaults(func=_cmd_replay)

    rec = sub.add_parser("recover", help="rewrite a truncated log (e.g. a killed run) into a valid one")
    rec.add_argument("log")
    rec.add_argument("--out", required=True)
    rec.set_defaults(func=_cmd_recover)

    from usv_mj.sweep import add_subcommands
    add_subcommands(sub)
    return p


def _run_options(p) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--duration", type=float, default=None, help="override simulation.duration [s]")
    p.add_argument("--seed", type=int, default=None, help="override simulation.seed")
    p.add_argument("--force", action="store_true", help="overwrite outputs already in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _video_options(p)


def _video_options(p) -> None:
    p.add_argument("--camera", default="top", help="top, chase:<vessel>, or a fixed camera of the scene")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=float, default=30.0)


# --- helpers -------------------------------------------------------------------------------
def _load(path: str, duration=None, seed=None):
    from usv_mj.scenario import ScenarioError, load
    try:
        scenario = load(path)
        if duration is not None or seed is not None:
            scenario = scenario.with_overrides(duration=duration, seed=seed)
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    return scenario


def _prepare_out(out: str, names: list[str], force: bool) -> Path:
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    existing = [n for n in names if (out_dir / n).exists()]
    if existing and not force:
        raise UsageError(f"--out {out}: {existing[0]} already exists; pass --force to overwrite it")
    out_dir.mkdir(parents=True, exist_ok=True)
    return out_dir


class _Progress:
    """One bar for a whole command: the simulation fills [0, split] %, the video the rest."""

    def __init__(self, quiet: bool, label: str, split: float = 100.0):
        self.bar, self.split = None, split
        if quiet or not sys.stderr.isatty() and not _env_flag("USV_MJ_PROGRESS"):
            return
        from tqdm import tqdm
        self.bar = tqdm(total=100, desc=label, unit="%", leave=False,
                        bar_format="{desc} {bar} {percentage:3.0f}% [{elapsed}<{remaining}]")

    def _set(self, percent: float, label: str | None = None) -> None:
        if self.bar is not None:
            if label:
                self.bar.set_description_str(label, refresh=False)
            self.bar.n = min(100.0, round(percent, 1))
            self.bar.refresh()

    def simulation(self, t, duration) -> None:
        self._set(self.split * t / max(duration, 1e-9))

    def video(self, frames, total) -> None:
        self._set(self.split + (100.0 - self.split) * frames / max(total, 1), "encoding video")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _env_flag(name: str) -> bool:
    import os
    return os.environ.get(name, "") not in ("", "0")


def simulate(scenario, out_dir: Path, *, seed=None, quiet=True, label="simulating", progress=None):
    """Build, run and log one scenario; returns the RunResult (also written: run.mcap, metrics.json)."""
    from usv_mj import metrics, recording
    from usv_mj.scene import hull_dimensions
    from usv_mj.sim import Simulation
    try:
        sim = Simulation(scenario, seed=seed)
    except ValueError as exc:
        raise UsageError(f"{scenario.path}: {exc}") from None
    meta = {"seed": sim.seed, "scenario": scenario.path, "command": shlex.join(sys.argv),
            "timestep": scenario.simulation["timestep"], "control_rate": scenario.simulation["control_rate"]}
    own = progress is None
    progress = progress or _Progress(quiet, label)
    started = time.perf_counter()
    with recording.Recorder(out_dir / "run.mcap", vessels=sim.names, scenario_text=scenario.text,
                            scenario_name=Path(scenario.path).name, metadata=meta) as rec:
        hulls = {name: hull_dimensions(sim.model, name) for name in sim.names}
        rec.write_scene(0.0, hulls=hulls, references=_reference_tracks(sim, scenario),
                        obstacles=scenario.obstacles)
        try:
            result = sim.run(recorder=rec, progress=progress.simulation)
        finally:
            if own:
                progress.close()
    wall = time.perf_counter() - started
    report = metrics.run_metrics(result, settle_after=scenario.simulation["settle_after"])
    report["wall_time"] = wall
    report["real_time_factor"] = float(result.arrays["t"][-1] / wall) if wall > 0 else None
    (out_dir / "metrics.json").write_text(json.dumps(report, indent=2, allow_nan=False, default=float) + "\n")
    return result, report


def _reference_tracks(sim, scenario) -> dict:
    import numpy as np
    t = np.linspace(0.0, scenario.simulation["duration"], 400)
    tracks = {}
    for reference, index in sim.references:
        if not getattr(reference, "precomputable", True):
            continue  # follows the measured leader: known only as the run goes
        samples = np.asarray(reference.sample(t)).reshape(len(t), len(index), 3, 3)  # vectorized in t
        for column, i in enumerate(index):
            tracks[sim.names[i]] = samples[:, column, 0, :2]
    return tracks


# --- commands ------------------------------------------------------------------------------
def _cmd_run(args) -> int:
    scenario = _load(args.scenario, args.duration, args.seed)
    outputs = ["run.mcap", "metrics.json"] + (["video.mp4"] if args.video else [])
    out_dir = _prepare_out(args.out, outputs, args.force)
    # Rendering costs about as much as a 1 ms simulation: split the bar evenly.
    progress = _Progress(args.quiet, "simulating", split=50.0 if args.video else 100.0)
    try:
        result, report = simulate(scenario, out_dir, seed=args.seed, progress=progress)
        if args.video:
            info = _render(result.simulation.model, out_dir / "run.mcap", out_dir / "video.mp4", args,
                           progress=progress.video)
    finally:
        progress.close()
    print(_summary(report, out_dir))
    if args.figures:
        from usv_mj import plotting
        for path in plotting.figures_from_log(out_dir / "run.mcap", out_dir):
            print(f"  figure: {path}")
    if args.video:
        print(f"  video: {out_dir / 'video.mp4'} ({info['frames']} frames, {info['backend']})")
    return EXIT_DIVERGED if result.diverged else 0


def _summary(report: dict, out_dir: Path) -> str:
    lines = [f"wrote {out_dir / 'run.mcap'} and {out_dir / 'metrics.json'}"
             f" ({report['real_time_factor']:.1f}x real time, status {report['status']})"]
    for name, m in report["vessels"].items():
        if "rms_position_error" not in m:
            lines.append(f"  {name}: open loop")
        elif m["rms_position_error"] is None:
            lines.append(f"  {name}: run ends before settle_after = {report['settle_after']:g} s; "
                         f"final position error {m['final_position_error']:.4g} m")
        else:
            lines.append(f"  {name}: rms position error {m['rms_position_error']:.4g} m after {report['settle_after']:g} s")
    return "\n".join(lines)


def _render(model, log_path: Path, video_path: Path, args, progress=None) -> dict:
    from usv_mj import recording, rendering
    rendering.select_backend()
    data = recording.read(log_path)
    times, qpos = _qpos_track(model, data)
    refs = {name: v["eta_d"][:, :2] for name, v in data.items() if "eta_d" in v}
    return rendering.render_video(model, times, qpos, video_path, fps=args.fps, width=args.width,
                                  height=args.height, camera=args.camera, references=refs,
                                  vessel_bodies=list(data), progress=progress)


def _qpos_track(model, data: dict):
    import numpy as np
    names = list(data)
    times = data[names[0]]["t"]
    qpos = np.zeros((len(times), model.nq))
    for name in names:
        adr = model.jnt_qposadr[model.joint(f"{name}_x").id]
        qpos[:, adr:adr + 3] = data[name]["eta"][: len(times)]
    return times, qpos


def _cmd_compare(args) -> int:
    from usv_mj import compare
    scenario = _load(args.scenario, args.duration, args.seed)
    controllers = [c for c in args.controllers.split(",") if c]
    observers = [o for o in args.observers.split(",") if o] if args.observers else None
    out_dir = _prepare_out(args.out, ["comparison.md", "comparison.json"], args.force)
    table = compare.run_comparison(scenario, controllers, observers, out_dir, quiet=args.quiet)
    print(table)
    return 0


def _cmd_bounds(args) -> int:
    from usv_mj import compare
    print(compare.bounds_report(_load(args.scenario)))
    return 0


def _existing_log(path: str) -> Path:
    log = Path(path)
    if not log.is_file():
        raise UsageError(f"{path}: no such log file")
    return log


def _cmd_info(args) -> int:
    from usv_mj import recording
    print(recording.info(_existing_log(args.log)))
    return 0


def _cmd_plot(args) -> int:
    from usv_mj import plotting
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    for path in plotting.figures_from_log(_existing_log(args.log), out_dir):
        print(path)
    return 0


def _cmd_replay(args) -> int:
    from usv_mj import recording
    from usv_mj.scenario import parse
    from usv_mj.sim import Simulation
    log = _existing_log(args.log)
    video = Path(args.video)
    if video.exists():
        raise UsageError(f"--video {video}: already exists; remove it first")
    meta = recording.read_metadata(log)
    name = Path(meta.get("scenario", "scenario.toml")).name
    text = recording.read_attachment(log, name)
    if text is None:
        raise UsageError(f"{log}: the log carries no scenario attachment {name!r}")
    model = Simulation(parse(text.decode(), f"{log}:{name}")).model
    info = _render(model, log, video, args)
    print(f"wrote {video} ({info['frames']} frames, {info['backend']})")
    return 0


def _cmd_recover(args) -> int:
    from usv_mj import recording
    out = Path(args.out)
    if out.exists():
        raise UsageError(f"--out {out}: already exists; choose another name")
    count = recording.recover(_existing_log(args.log), out)
    print(f"recovered {count} messages into {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
