"""MuJoCo's stage timers, which usv_mj turns off: a clock that reads 0.

MuJoCo 4 times every stage of ``mj_step`` (``data.timer``: position, velocity, actuation,
constraint, ... and each Runge-Kutta stage's) with the system clock when no ``mjcb_time`` callback
is set: a ``clock_gettime`` call per stage and timer, ~25 % of a bare RK4 step of one CyberShip II
hull on this machine (``python bench/profile_step.py`` prints the bare step with MuJoCo's clock
and with this one side by side). The timers only record durations; they do not touch the
physics, so the trajectory is the same bit for bit (``tests/test_clock.py``).

Like the hydrodynamic ``mjcb_passive`` (usv_mj/coupling.py), ``mjcb_time`` is process-global:
:func:`install` sets this clock once, when usv_mj installs its callback, and never replaces a
timer callback that is already set (e.g. the user's own). ``data.timer`` then reads zero
durations (the counts still advance). To profile with MuJoCo's timers, set the environment
variable ``USV_MJ_MUJOCO_TIMERS=1`` before the first simulation is built, or call
``mujoco_timers(True)`` at any time (``False`` turns them off again).
"""
from __future__ import annotations

import os

import mujoco
import numba
from numba import types

from usv_mj.numba_start import blas_check_by_file

ENV = "USV_MJ_MUJOCO_TIMERS"


def _zero_clock():
    return 0.0


with blas_check_by_file():  # the first numba load of an import of usv_mj.coupling: numba starts here
    _zero_clock = numba.cfunc(types.float64(), cache=True)(_zero_clock)

_CLOCK = _zero_clock.ctypes  # the one object handed to MuJoCo (timers_on compares with it)
_decided = False


def install() -> None:
    """Turn MuJoCo's timers off, once per process, unless ``USV_MJ_MUJOCO_TIMERS=1`` or a timer
    callback is already set."""
    global _decided
    if _decided:
        return
    _decided = True
    if os.environ.get(ENV, "") not in ("", "0") or mujoco.get_mjcb_time() is not None:
        return
    mujoco.set_mjcb_time(_CLOCK)


def mujoco_timers(on: bool) -> None:
    """``True``: MuJoCo's own clock times each stage again (``data.timer``); ``False``: it reads 0."""
    global _decided
    _decided = True
    mujoco.set_mjcb_time(None if on else _CLOCK)


def timers_on() -> bool:
    """Whether ``data.timer`` measures durations (usv_mj's clock is not the one installed)."""
    return mujoco.get_mjcb_time() is not _CLOCK
