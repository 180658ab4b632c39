"""``usv-mj run``, ``compare`` and ``bounds``: argument handling and messages; the work is library code."""
from __future__ import annotations

import shlex
import sys
from pathlib import Path

from usv_mj.cli.common import EXIT_DIVERGED, Progress, UsageError, load, prepare_out, video_settings


def cmd_run(args) -> int:
    from usv_mj import rendering, run
    scenario = load(args.scenario, args.duration, args.seed)
    video = video_settings(args, scenario) if args.video else None
    outputs = ["run.mcap", "metrics.json"] + (["video.mp4"] if args.video else [])
    out_dir = prepare_out(args.out, outputs, args.force)
    # Rendering costs about as much as a 1 ms simulation: split the bar evenly.
    progress = Progress(args.quiet, "simulating", split=50.0 if args.video else 100.0)
    try:
        try:
            result, report = run.simulate(scenario, out_dir, command=shlex.join(sys.argv), progress=progress.simulation)
        except ValueError as exc:
            raise UsageError(f"{scenario.path}: {exc}") from None
        if video is not None:
            rendering.select_backend()
            info = rendering.render_log(result.simulation.model, out_dir / "run.mcap", out_dir / "video.mp4",
                                  fps=video.fps, width=video.width, height=video.height, camera=video.camera,
                                  progress=progress.video)
    finally:
        progress.close()
    print(summary(report, out_dir))
    if args.figures:
        from usv_mj import plotting
        for path in plotting.figures_from_log(out_dir / "run.mcap", out_dir):
            print(f"  figure: {path}")
    if video is not None:
        print(f"  video: {out_dir / 'video.mp4'} ({info['frames']} frames, {info['backend']})")
    return EXIT_DIVERGED if result.diverged else 0


def summary(report: dict, out_dir: Path) -> str:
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


def cmd_compare(args) -> int:
    from usv_mj import compare
    scenario = load(args.scenario, args.duration, args.seed)
    controllers = [c for c in args.controllers.split(",") if c]
    observers = [o for o in args.observers.split(",") if o] if args.observers else None
    try:
        runs = compare.variants(scenario, controllers, observers)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    out_dir = prepare_out(args.out, ["comparison.md", "comparison.json"], args.force)
    progress = Progress(args.quiet, "comparing")
    try:
        table = compare.run_comparison(runs, out_dir, progress=progress.simulation)
    finally:
        progress.close()
    print(table)
    return 0


def cmd_bounds(args) -> int:
    from usv_mj import compare
    print(compare.bounds_report(load(args.scenario)))
    return 0
