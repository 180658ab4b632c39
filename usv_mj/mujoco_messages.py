"""MuJoCo's warnings and fatal errors in a usv_mj process: Python's ``logging``, not the terminal
and ``MUJOCO_LOG.TXT``.

MuJoCo's default handler prints every warning (``Nan, Inf or huge value in QACC at DOF 0. The
simulation is unstable. ...``) on stderr and appends it to ``MUJOCO_LOG.TXT`` in the current
directory, whether ``mj_step`` was called through the Python bindings or from usv_mj's compiled
loops (which call it directly); a diverging ``usv-mj run`` printed a screenful of them and left
that file in the user's directory. usv_mj reports a bad state itself (``SimulationDiverged``
names MuJoCo's warning and the dof from ``data.warning``), so, once per process, when usv_mj
installs its hydrodynamic callback (:func:`install`, from usv_mj/coupling.py):

* warnings go to the logger ``usv_mj.mujoco`` (level WARNING), through MuJoCo's user warning
  handler (``mujoco.set_mju_user_warning``); the logger has a ``NullHandler``, so they are
  silent unless the application configures ``logging`` (e.g. ``logging.basicConfig()``);
  :func:`kept_warnings` collects a run's first ones (``usv_mj.run.simulate``: its ``metrics.json``).
  A warning handler that is already set (the user's own) is kept.
* a fatal error (``mju_error``, e.g. an arena overflow ``mj_stackAlloc: out of memory``) raised
  inside compiled code -- where the bindings cannot turn it into ``mujoco.FatalError``, and the
  caller's frames cannot be unwound -- runs the clean-ups registered with :func:`on_fatal`, the
  innermost first (usv_mj/fastloop_records.py hands the failing call's complete records to the log,
  then ``usv_mj.run.record`` finishes it: status ``failed``, ``FatalError: <MuJoCo's message>`` as
  the reason), prints one line on stderr and ends the process with exit code 1 (MuJoCo's own),
  instead of MuJoCo's terminal message and log file. Through the bindings, errors still raise
  ``mujoco.FatalError`` (they install their own handler around each call). An error handler that
  is already set is kept.
"""
from __future__ import annotations

import contextlib
import ctypes
import itertools
import logging
import os
import sys

import mujoco

LOGGER = logging.getLogger("usv_mj.mujoco")
LOGGER.addHandler(logging.NullHandler())
EXIT_FATAL = 1  # MuJoCo's default handler's exit code (EXIT_FAILURE)

_HOOKS: dict[int, object] = {}  # token -> fn(message), in registration order
_TOKENS = itertools.count()
_ERROR_HANDLER = ctypes.CFUNCTYPE(None, ctypes.c_char_p)
_installed: list = []  # the ctypes callback handed to MuJoCo (kept alive), once installed


def _warning(message: str) -> None:
    LOGGER.warning("%s", message)


def _fatal(text: bytes | None) -> None:
    """MuJoCo's ``mju_user_error``: never returns (MuJoCo's code after ``mju_error`` expects that)."""
    try:
        message = (text or b"unknown error").decode("utf-8", "replace").strip()
        for hook in reversed(list(_HOOKS.values())):  # the innermost first
            try:
                hook(message)
            except BaseException:  # noqa: BLE001 (the process ends either way; the next clean-up still runs)
                pass
        line = "; ".join(part.strip() for part in message.splitlines() if part.strip())
        sys.stderr.write(f"usv-mj: error: MuJoCo: {line}\n")
        sys.stderr.flush()
    finally:
        os._exit(EXIT_FATAL)


def _library() -> ctypes.CDLL:
    from usv_mj.fastloop_kernels import _MUJOCO  # noqa: PLC0415 (the libmujoco the compiled loops call)
    return _MUJOCO


def install() -> None:
    """Route MuJoCo's warnings to :data:`LOGGER` and its fatal errors to :func:`_fatal`, once per
    process, keeping any handler that is already set."""
    if _installed:
        return
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_warning)
    slot = ctypes.c_void_p.in_dll(_library(), "mju_user_error")
    callback = _ERROR_HANDLER(_fatal)
    if not slot.value:
        slot.value = ctypes.cast(callback, ctypes.c_void_p).value
    _installed.append(callback)


@contextlib.contextmanager
def on_fatal(clean_up):
    """``clean_up(message)`` runs if MuJoCo raises a fatal error in compiled code meanwhile (then
    the process ends: :func:`_fatal`); the innermost registration runs first."""
    token = next(_TOKENS)
    _HOOKS[token] = clean_up
    try:
        yield
    finally:
        _HOOKS.pop(token, None)


class _Kept(logging.Handler):
    def __init__(self, into: list, limit: int):
        super().__init__(logging.WARNING)
        self.into, self.limit = into, limit

    def emit(self, record) -> None:
        if len(self.into) < self.limit:
            self.into.append(record.getMessage())


@contextlib.contextmanager
def kept_warnings(limit: int = 20):
    """The list of the first ``limit`` MuJoCo warnings logged meanwhile (their text)."""
    kept: list[str] = []
    handler = _Kept(kept, limit)
    LOGGER.addHandler(handler)
    try:
        yield kept
    finally:
        LOGGER.removeHandler(handler)
