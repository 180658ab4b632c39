"""What every ``usv-mj`` command shares: usage errors, exit codes, options, loading, output folders, progress."""
from __future__ import annotations

import os
import sys
from pathlib import Path

EXIT_USAGE = 2
EXIT_DIVERGED = 3


class UsageError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


def run_options(p) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--duration", type=float, default=None, help="override simulation.duration [s]")
    p.add_argument("--seed", type=int, default=None, help="override simulation.seed")
    p.add_argument("--force", action="store_true", help="overwrite outputs already in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def video_options(p) -> None:
    p.add_argument("--camera", default=None, help="top, chase:<vessel>, or a fixed camera of the scene "
                                                  "(default: the scenario's [video] table, else top)")
    p.add_argument("--width", type=int, default=None, help="frame width [px] (default 640)")
    p.add_argument("--height", type=int, default=None, help="frame height [px] (default 480)")
    p.add_argument("--fps", type=float, default=None, help="frames per second (default 30)")


def video_settings(args, scenario=None):
    """The scenario's [video] table (or its defaults) with the command line's options applied."""
    import dataclasses

    from usv_mj.scenario import VideoSpec
    from usv_mj.specs import SpecError
    base = scenario.video if scenario is not None else VideoSpec()
    changes = {k: getattr(args, k) for k in ("camera", "width", "height", "fps") if getattr(args, k, None) is not None}
    try:
        return dataclasses.replace(base, **changes)
    except SpecError as exc:
        raise UsageError(f"--{exc.key} {exc.value!r}: {exc.expected}") from None


def load(path: str, duration=None, seed=None):
    """The scenario of a path or bundled name, with ``--duration``/``--seed`` applied."""
    from usv_mj.scenario import ScenarioError, load as load_scenario
    try:
        scenario = load_scenario(path)
        if duration is not None or seed is not None:
            scenario = scenario.with_simulation(duration=duration, seed=seed)
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    return scenario


def prepare_out(out: str, names: list[str], force: bool) -> Path:
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    existing = [n for n in names if (out_dir / n).exists()]
    if existing and not force:
        raise UsageError(f"--out {out}: {existing[0]} already exists; pass --force to overwrite it")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the folder: {exc.strerror}") from None
    return out_dir


def existing_log(path: str) -> Path:
    log = Path(path)
    if not log.is_file():
        raise UsageError(f"{path}: no such log file")
    return log


def env_flag(name: str) -> bool:
    return os.environ.get(name, "") not in ("", "0")


class Progress:
    """One bar for a whole command: the simulation fills [0, split] %, the video the rest."""

    def __init__(self, quiet: bool, label: str, split: float = 100.0):
        self.bar, self.split = None, split
        if quiet or not sys.stderr.isatty() and not env_flag("USV_MJ_PROGRESS"):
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
