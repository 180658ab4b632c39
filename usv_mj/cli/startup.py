"""How the ``usv-mj`` process starts and ends: the garbage collector and MuJoCo's GL import.

Only the command line's own process does this (:func:`usv_mj.cli.main` called without
``argv``, as the ``usv-mj`` script and ``python -m usv_mj.cli`` call it); a caller that passes
``argv`` (tests, scripts) keeps its collector as it is. Results do not depend on any of it.

- The collector is off while a command imports its modules (:func:`begin`): numba, MuJoCo and
  numpy make ~10^6 objects that the collector scanned again and again as they were made
  (~0.13 s of CPU in a 1 s ``usv-mj run``). When the imports are done (:func:`imports_done`)
  what they made is frozen (``gc.freeze``: kept, never scanned again) and the collector runs as
  usual for the rest of the command, however long it is.
- Before the interpreter exits (:func:`end`) everything is frozen too: its finalization
  otherwise scans numba's objects again (~0.25 s of CPU after a 1 s run's last line).
- :func:`import_mujoco` imports MuJoCo without a GL context when the command renders nothing
  and ``MUJOCO_GL`` is unset (``MUJOCO_GL=disable`` while ``mujoco`` imports; then unset again):
  unset, ``import mujoco`` imports GLFW, which no command of usv-mj uses for offscreen frames
  (~0.05 s of CPU, ~0.02 s net: numba's start imports the ``cffi`` and ``pycparser`` it pulls
  in); :mod:`usv_mj.rendering.backend` points ``mujoco.GLContext`` at the backend it chooses,
  whenever ``mujoco`` was imported.

``bench/profile_coldstart.py`` prints the phases of a cold run; ``tests/test_startup.py`` checks this.
"""
from __future__ import annotations

import gc
import os
import sys

_STATE = {"disabled": False}


def begin() -> None:
    """The command line's start: no collection while the command's modules are imported."""
    if gc.isenabled():
        gc.disable()
        _STATE["disabled"] = True


def imports_done() -> None:
    """Freeze what the imports made and collect as usual from here (if :func:`begin` stopped it)."""
    if _STATE["disabled"]:
        _STATE["disabled"] = False
        gc.freeze()
        gc.enable()


def end() -> None:
    """Just before the interpreter exits: freeze everything, so that finalization scans nothing."""
    imports_done()
    gc.freeze()


def import_mujoco(renders: bool) -> None:
    """``import mujoco``, without its GL context if ``renders`` is false and ``MUJOCO_GL`` is unset."""
    user = os.environ.get("MUJOCO_GL")
    if renders or "mujoco" in sys.modules or (user or "").strip():
        import mujoco  # noqa: F401
        return
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco  # noqa: F401
    finally:
        if user is None:
            del os.environ["MUJOCO_GL"]
        else:
            os.environ["MUJOCO_GL"] = user
