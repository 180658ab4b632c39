"""What every ``usv-mj`` command shares: usage errors, exit codes, options, loading, output folders, progress."""
from __future__ import annotations

import os
import sys
from pathlib import Path

EXIT_USAGE = 2
EXIT_DIVERGED = 3
EXIT_MUJOCO = 1  # a MuJoCo fatal error (usv_mj.mujoco_messages.EXIT_FATAL, MuJoCo's own exit code)


class UsageError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


class Interrupted(Exception):
    """A run stopped by SIGINT/SIGTERM: ``message`` is printed, ``code`` is the exit code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


def os_error_line(exc: OSError) -> str:
    """One line for an OSError: the file, the reason (ENOSPC, EROFS, ENOTDIR, EACCES, ...)."""
    where = exc.filename if exc.filename is not None else "output"
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"{where}: {reason}"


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


_LOCKS: list[int] = []  # output folder locks held until the process exits


def prepare_out(out: str, names: list[str], force: bool) -> Path:
    """The output folder, created and locked (a second concurrent command into it fails at once);
    ``names`` that exist (symlinks included) need ``force``. A killed run's ``run.mcap.partial``
    also needs ``force`` (it may still be recovered); with ``force`` it is removed."""
    from usv_mj.recording.files import FolderBusy, lock_folder
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        _LOCKS.append(lock_folder(out_dir))
    except FolderBusy:
        raise UsageError(f"--out {out}: another usv-mj command is writing into this folder") from None
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create or lock the folder: {exc.strerror or exc}") from None
    partials = [f"{n}.partial" for n in names if n.endswith(".mcap")]
    existing = [n for n in names + partials if os.path.lexists(out_dir / n)]
    if existing and not force:
        hint = " (a killed run's log: `usv-mj recover` it)" if existing[0].endswith(".partial") else ""
        raise UsageError(f"--out {out}: {existing[0]} already exists{hint}; pass --force to overwrite it")
    for name in partials:
        if os.path.lexists(out_dir / name):
            os.unlink(out_dir / name)
    return out_dir


def release_locks() -> None:
    """Release the output folder locks taken by :func:`prepare_out` (at the end of a command)."""
    while _LOCKS:
        os.close(_LOCKS.pop())


def place_figures(draw, out_dir: Path, force: bool) -> list[Path]:
    """Draw figures (``draw(folder) -> [paths]``) into a temporary folder beside ``out_dir``,
    then move them in; an existing figure needs ``force`` (then nothing is moved)."""
    import shutil
    import tempfile
    tmp = Path(tempfile.mkdtemp(prefix=".figures.", dir=out_dir))
    try:
        drawn = [Path(p) for p in draw(tmp)]
        targets = [out_dir / p.relative_to(tmp) for p in drawn]
        existing = [t for t in targets if os.path.lexists(t)]
        if existing and not force:
            raise UsageError(f"{existing[0]}: already exists; pass --force to overwrite it")
        for src, dst in zip(drawn, targets):
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
        return targets
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def check_video(path: Path, info: dict) -> None:
    """A video the encoder says it wrote: frames, and a non-empty file."""
    if not info.get("frames") or not path.is_file() or path.stat().st_size == 0:
        raise UsageError(f"{path}: the video encoder wrote no file ({info.get('frames', 0)} frames)")


def check_camera(camera: str, sim) -> None:
    """``--camera``: top, chase:<a vessel of the run>, or a camera of the scene's model."""
    from usv_mj.rendering import cameras
    if camera.startswith("chase:") and camera[6:] not in sim.names:
        raise UsageError(f"--camera {camera}: no vessel {camera[6:]!r}; expected chase:<one of {', '.join(sim.names)}>")
    try:
        cameras.make_camera(sim.model, camera, cameras.vessel_body_ids(sim.model, None), 4 / 3)
    except ValueError as exc:
        raise UsageError(f"--camera {camera}: {exc}") from None


MCAP_MAGIC = b"\x89MCAP0\r\n"  # the first 8 bytes of every MCAP file (a killed run's too)


def existing_log(path: str) -> Path:
    """``path`` as an existing MCAP file, else a UsageError naming it (``info``, ``plot``,
    ``replay``, ``recover``, ``export``: e.g. ``usv-mj info metrics.json`` is refused)."""
    log = Path(path)
    if not log.is_file():
        raise UsageError(f"{path}: no such log file")
    with open(log, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise UsageError(f"{path}: not an MCAP file (no MCAP magic at its start)")
    return log


def env_flag(name: str) -> bool:
    return os.environ.get(name, "") not in ("", "0")


class Progress:
    """One progress display for a whole command: the simulation fills [0, split] %, the video the
    rest. On a terminal (or with ``USV_MJ_PROGRESS=1``) a bar; otherwise (a pipe, a log file, CI)
    plain lines on stderr, one each :data:`LINE_STEP` percent, so a long run does not look hung."""

    LINE_STEP = 10.0  # percent between two plain progress lines

    def __init__(self, quiet: bool, label: str, split: float = 100.0):
        self.bar, self.split, self.label = None, split, label
        self.lines = not quiet and not sys.stderr.isatty() and not env_flag("USV_MJ_PROGRESS")
        self._next_line = self.LINE_STEP
        if quiet or self.lines:
            return
        from tqdm import tqdm
        self.bar = tqdm(total=100, desc=label, unit="%", leave=False,
                        bar_format="{desc} {bar} {percentage:3.0f}% [{elapsed}<{remaining}]")

    def _set(self, percent: float, label: str | None = None) -> None:
        if label:
            self.label = label
        if self.lines and percent >= self._next_line - 1e-9:
            print(f"{self.label}: {min(100.0, percent):3.0f}%", file=sys.stderr, flush=True)
            self._next_line = (percent // self.LINE_STEP + 1) * self.LINE_STEP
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
