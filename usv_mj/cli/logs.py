"""``usv-mj info``, ``plot``, ``replay`` and ``recover``: commands on an existing log.

A log is input like a scenario: a hostile one (a decompression bomb, deep JSON, an attachment
that is not a valid scenario, unknown vessels, too many vessels) is refused with one line.
"""
from __future__ import annotations

import os
from pathlib import Path

from usv_mj.cli.common import UsageError, check_camera, check_video, existing_log, place_figures, video_settings
from usv_mj.recording.files import replacing



def cmd_info(args) -> int:
    from usv_mj import recording
    print(recording.info(existing_log(args.log)))
    return 0


def cmd_plot(args) -> int:
    from usv_mj import plotting
    log = existing_log(args.log)
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out_dir}: exists and is not a folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        paths = place_figures(lambda d: plotting.figures_from_log(log, d), out_dir, args.force)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for path in paths:
        print(path)
    return 0


def _scenario_of(log: Path):
    """The scenario attached to ``log``, parsed and checked against the logged vessels."""
    from usv_mj import recording
    from usv_mj.scenario import MAX_VESSELS, ScenarioError, parse
    meta = recording.read_metadata(log)
    name = Path(meta.get("scenario", "scenario.toml")).name
    text = recording.read_attachment(log, name)
    if text is None:
        raise UsageError(f"{log}: the log carries no scenario attachment {name!r}")
    try:
        scenario = parse(text.decode("utf-8"), f"{log}:{name}")
    except (ScenarioError, ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise UsageError(f"{log}: its scenario attachment cannot be rebuilt: {exc}") from None
    if len(scenario.vessels) > MAX_VESSELS:  # parse refuses more; a guard should it ever change
        raise UsageError(f"{log}: its scenario attachment has {len(scenario.vessels)} vessels; "
                         f"replay builds at most {MAX_VESSELS}")
    return scenario


def cmd_replay(args) -> int:
    from usv_mj import recording, rendering
    from usv_mj.compose import compose
    log = existing_log(args.log)
    video = Path(args.video)
    if os.path.lexists(video) and not args.force:
        raise UsageError(f"--video {video}: already exists; pass --force to overwrite it")
    scenario = _scenario_of(log)
    settings = video_settings(args, scenario)
    logged = list(recording.read(log))
    names = [v.name for v in scenario.vessels]
    unknown = [v for v in logged if v not in names]
    if unknown or not logged:
        raise UsageError(f"{log}: logged vessels {unknown or 'none'} are not the attachment's vessels {names}")
    try:
        plant = compose(scenario).plant
    except ValueError as exc:
        raise UsageError(f"{log}: its scenario attachment cannot be rebuilt: {exc}") from None
    check_camera(settings.camera, _Names(plant.model, names))
    rendering.select_backend()
    with replacing(video, "part.mp4") as tmp:
        info = rendering.render_log(plant.model, log, tmp, fps=settings.fps, width=settings.width,
                                    height=settings.height, camera=settings.camera)
        check_video(tmp, info)
    print(f"wrote {video} ({info['frames']} frames, {info['backend']})")
    return 0


class _Names:
    """What :func:`check_camera` reads of a simulation: ``model`` and ``names``."""

    def __init__(self, model, names):
        self.model, self.names = model, names


def cmd_recover(args) -> int:
    from usv_mj import recording
    out = Path(args.out)
    log = existing_log(args.log)
    if os.path.lexists(out) and not args.force:
        raise UsageError(f"--out {out}: already exists; pass --force to overwrite it")
    if out.resolve() == log.resolve():
        raise UsageError(f"--out {out}: is the log being recovered; choose another name")
    count = recording.recover(log, out)
    print(f"recovered {count} messages into {out}")
    return 0
