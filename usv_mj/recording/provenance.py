"""Provenance of a log: package versions, the source tree's commit, the command line.

:func:`default_metadata` is the ``usv-mj`` metadata record every log starts with; MuJoCo's
version is read from the installed distribution, without importing ``mujoco``. Versions and the
commit are looked up once per process (the code that runs was loaded at import; the lookups cost
~30 ms of metadata parsing and two ``git`` processes, which a benchmark's repeated runs would pay).
"""
from __future__ import annotations

import functools
import platform
import shlex
import subprocess
import sys
import tomllib
from datetime import datetime, timezone
from importlib import metadata as _pkg_metadata
from pathlib import Path

import numpy as np

METADATA_NAME = "usv-mj"  # the record default_metadata() fills
_REPO = Path(__file__).resolve().parents[2]  # usv_mj/recording/provenance.py -> the source tree
_GIT_TIMEOUT_S = 5


@functools.cache
def version(package: str) -> str:
    """The installed version of ``package``; for ``usv-mj`` run from an uninstalled source tree,
    its ``pyproject.toml`` version; ``"unknown"`` otherwise."""
    try:
        return _pkg_metadata.version(package)
    except _pkg_metadata.PackageNotFoundError:
        pass
    if package == "usv-mj":  # running from a source tree that is not installed
        try:
            with open(_REPO / "pyproject.toml", "rb") as f:
                return str(tomllib.load(f)["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            pass
    return "unknown"


@functools.cache
def git_commit() -> str:
    """The source tree's commit (+ "-dirty" with local changes), or "" outside a checkout."""
    if not (_REPO / ".git").exists():
        return ""
    try:
        head = subprocess.run(["git", "-C", str(_REPO), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=_GIT_TIMEOUT_S, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(_REPO), "diff", "--quiet", "HEAD", "--",
                                "usv_mj"], capture_output=True,
                               timeout=_GIT_TIMEOUT_S).returncode != 0
    except (OSError, subprocess.SubprocessError):
        return ""
    return head + ("-dirty" if dirty else "")


def default_metadata(vessels: list[str]) -> dict[str, str]:
    """Versions and provenance: what a log needs to say how it was made."""
    return {
        "usv_mj_version": version("usv-mj"),
        "git_commit": git_commit(),
        "mujoco_version": version("mujoco"),
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "mcap_version": version("mcap"),
        "platform": platform.platform(),
        "command_line": shlex.join(sys.argv),
        "vessels": ",".join(vessels),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
