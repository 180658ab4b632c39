"""The mjData field offsets that :mod:`usv_mj.coupling` measures, kept on disk per MuJoCo build.

``usv_mj.coupling._discover_offsets`` finds where ``qpos``, ``qvel``, ..., ``time`` and
``ncon`` sit in the raw ``mjData`` struct by compiling and stepping a dozen probe models
(~70 ms of CPU, paid by every process at import: a fifteenth of a cold 1 s ``usv-mj run``).
The layout is fixed by the MuJoCo library file, so :func:`offsets` measures it once and keeps it
in ``$USV_MJ_CACHE/layout`` (else ``$XDG_CACHE_HOME/usv_mj/layout``, ``~/.cache``) under a key
made of MuJoCo's version, the identity of its library files (path, size, modification time,
inode: any reinstall or rebuild gives a new key, as Python's bytecode cache does) and the bytes
of the measuring module (a change to the measurement gives a new key). A missing, unreadable or
malformed entry is measured again; an unwritable cache just measures every time. The pointer
and ``time`` offsets are still verified on every model the coupling registers
(``coupling.check_layout``).
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Callable

__all__ = ["offsets", "cache_dir", "key"]


def cache_dir() -> Path:
    root = os.environ.get("USV_MJ_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "usv_mj"
    return Path(root) / "layout"


def key(measure: Callable[[], dict]) -> str:
    """The cache key of ``measure``'s result on the MuJoCo that is imported (see the module)."""
    import mujoco
    folder = Path(mujoco.__file__).resolve().parent
    digest = hashlib.sha256(f"{mujoco.__version__}\n{sys.platform}\n".encode())
    files = sorted(p for p in folder.iterdir() if p.name.startswith(("libmujoco", "_structs")))
    for path in files:
        st = path.stat()
        digest.update(f"{path.resolve()} {st.st_size} {st.st_mtime_ns} {st.st_ino}\n".encode())
    digest.update(Path(sys.modules[measure.__module__].__file__).read_bytes())
    return f"mjdata_offsets_{digest.hexdigest()[:24]}" if files else ""


def offsets(measure: Callable[[], dict[str, int]], names: tuple[str, ...]) -> dict[str, int]:
    """``measure()`` (a dict of the field ``names`` to byte offsets), from the cache if it holds it."""
    name = key(measure)
    path = cache_dir() / f"{name}.json"
    if name:
        try:
            stored = json.loads(path.read_text())
            if sorted(stored) == sorted(names) and all(type(v) is int and v >= 0 for v in stored.values()):
                return {n: stored[n] for n in names}  # in the measured order
        except (OSError, ValueError, AttributeError):
            pass  # missing or malformed: measured again below
    found = measure()
    if name:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(found))
            tmp.replace(path)
        except OSError:
            pass  # no writable cache: measured in every process
    return found
