"""``usv-mj info``, ``plot``, ``replay`` and ``recover``: commands on an existing log."""
from __future__ import annotations

from pathlib import Path

from usv_mj.cli.common import UsageError, existing_log, video_settings


def cmd_info(args) -> int:
    from usv_mj import recording
    print(recording.info(existing_log(args.log)))
    return 0


def cmd_plot(args) -> int:
    from usv_mj import plotting
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    for path in plotting.figures_from_log(existing_log(args.log), out_dir):
        print(path)
    return 0


def cmd_replay(args) -> int:
    from usv_mj import recording, rendering
    from usv_mj.compose import compose
    from usv_mj.scenario import ScenarioError, parse
    log = existing_log(args.log)
    video = Path(args.video)
    if video.exists():
        raise UsageError(f"--video {video}: already exists; remove it first")
    meta = recording.read_metadata(log)
    name = Path(meta.get("scenario", "scenario.toml")).name
    text = recording.read_attachment(log, name)
    if text is None:
        raise UsageError(f"{log}: the log carries no scenario attachment {name!r}")
    try:
        scenario = parse(text.decode(), f"{log}:{name}")
        model = compose(scenario).plant.model
    except (ScenarioError, ValueError, UnicodeDecodeError) as exc:
        raise UsageError(f"{log}: its scenario attachment cannot be rebuilt: {exc}") from None
    settings = video_settings(args, scenario)
    rendering.select_backend()
    info = rendering.render_log(model, log, video, fps=settings.fps, width=settings.width, height=settings.height,
                          camera=settings.camera)
    print(f"wrote {video} ({info['frames']} frames, {info['backend']})")
    return 0


def cmd_recover(args) -> int:
    from usv_mj import recording
    out = Path(args.out)
    if out.exists():
        raise UsageError(f"--out {out}: already exists; choose another name")
    count = recording.recover(existing_log(args.log), out)
    print(f"recovered {count} messages into {out}")
    return 0
