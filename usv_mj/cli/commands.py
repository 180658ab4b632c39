"""``usv-mj run``, ``compare`` and ``bounds``: argument handling and messages; the work is library code."""
from __future__ import annotations

import shlex
import sys
from pathlib import Path

from usv_mj.cli.common import (EXIT_DIVERGED, Interrupted, Progress, UsageError, check_camera, check_video, load, place_figures,
                               prepare_out, video_settings)
from usv_mj.cli.live_commands import check_options as check_live_options, serving
from usv_mj.recording.files import replacing


def cmd_run(args) -> int:
    from usv_mj.cli.startup import import_mujoco, imports_done
    import_mujoco(renders=args.video)
    from usv_mj import rendering, run
    imports_done()
    check_live_options(args)
    scenario = load(args.scenario, args.duration, args.seed)
    video = video_settings(args, scenario) if args.video else None
    outputs = ["run.mcap", "metrics.json"] + (["video.mp4"] if args.video else [])
    out_dir = prepare_out(args.out, outputs, args.force)
    if len(scenario.vessels) >= 100 and not args.quiet:  # ~5 ms a vessel (bench/bench_build.py)
        print(f"building {len(scenario.vessels)} vessels ...", file=sys.stderr, flush=True)
    # Rendering costs about as much as a 1 ms simulation: split the bar evenly.
    progress = Progress(args.quiet, "simulating", split=50.0 if args.video else 100.0)
    check = (lambda sim: check_camera(video.camera, sim)) if video is not None else None
    try:
        try:
            with serving(args, scenario, progress.simulation) as (live, paced):
                result, report = run.simulate(scenario, out_dir, command=shlex.join(sys.argv), progress=paced,
                                              check=check, live=live)
        except ValueError as exc:
            raise UsageError(f"{scenario.path}: {exc}") from None
        except (KeyboardInterrupt, SystemExit) as exc:
            raise _interrupted(exc, out_dir) from None
        if video is not None:
            rendering.select_backend()
            with replacing(out_dir / "video.mp4", "part.mp4") as tmp:
                info = rendering.render_log(result.simulation.model, out_dir / "run.mcap", tmp,
                                            fps=video.fps, width=video.width, height=video.height,
                                            camera=video.camera, progress=progress.video)
                check_video(tmp, info)
    finally:
        progress.close()
    print(summary(report, out_dir))
    if args.figures:
        from usv_mj import plotting
        for path in place_figures(lambda d: plotting.figures_from_log(out_dir / "run.mcap", d), out_dir, args.force):
            print(f"  figure: {path}")
    if video is not None:
        print(f"  video: {out_dir / 'video.mp4'} ({info['frames']} frames, {info['backend']})")
    return EXIT_DIVERGED if result.diverged else 0


def _interrupted(exc: BaseException, out_dir: Path) -> Interrupted:
    """The one line for a run stopped by a signal: what was kept, if anything."""
    code = 130 if isinstance(exc, KeyboardInterrupt) else (exc.code if isinstance(exc.code, int) else 1)
    name = "SIGINT" if code == 130 else ("SIGTERM" if code == 143 else f"exit {code}")
    log = out_dir / "run.mcap"
    if log.is_file():
        return Interrupted(code, f"interrupted by {name}; the log so far is kept: {log} (status interrupted)")
    return Interrupted(code, f"interrupted by {name} before the log was started; nothing was written")


def summary(report: dict, out_dir: Path) -> str:
    rtf = report.get("real_time_factor")
    lines = [f"wrote {out_dir / 'run.mcap'} and {out_dir / 'metrics.json'}"
             f" ({f'{rtf:.1f}x real time, ' if rtf is not None else ''}status {report['status']})"]
    d = report.get("divergence")
    if d:
        where = f" in {d['vessel']}" if d.get("vessel") else ""
        lines.append(f"  diverged at t = {d['time']:.3f} s{where}: {d['reason']}")
    if report.get("status") == "stopped":
        lines.append(f"  stopped at t = {report['stopped_at']:.3f} s: {report['stop_reason']}")
    for e in report.get("envelope_excursions") or []:
        lines.append(f"  {e['vessel']}: {e['quantity']} {e['value']:.4g} {e['unit']} beyond its envelope "
                     f"{e['envelope']:g} {e['unit']} from t = {e['t']:g} s (reported, not stopped)")
    for name, m in report["vessels"].items():
        if "rms_position_error" not in m:
            lines.append(f"  {name}: open loop")
        elif m["rms_position_error"] is None:
            final = m.get("final_position_error")
            lines.append(f"  {name}: no rms position error after settle_after = {report['settle_after']:g} s; "
                         f"final position error {_number(final, ' m')}")
        else:
            lines.append(f"  {name}: rms position error {m['rms_position_error']:.4g} m after {report['settle_after']:g} s")
    lines += _fleet_lines(report)
    return "\n".join(lines)


def _fleet_lines(report: dict) -> list[str]:
    """What metrics.json says of the fleet: formation errors, contacts, the closest approach."""
    lines = []
    for name, f in ((report.get("formation") or {}).get("followers") or {}).items():
        lines.append(f"  {name}: formation settling {_number(f.get('formation_settling_time'), ' s')}, "
                     f"final formation error {_number(f.get('formation_final_error'), ' m')}")
    fleet = report.get("fleet") or {}
    if len(report["vessels"]) > 1 and fleet:
        lines.append(f"  fleet: {fleet.get('collisions', 0)} collisions, minimum separation "
                     f"{_number(fleet.get('min_separation'), ' m')}")
    return lines


def _number(value, unit: str = "") -> str:
    return f"{value:.4g}{unit}" if isinstance(value, (int, float)) else "undefined"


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
