"""Tracking laws: FTFISM-TTC (the paper), backstepping-TTC, TSM-TTC, PID and open loop.

Each law maps the fleet's state ``(n, 3)``, stacked reference samples ``(n, 3, 3)`` and any
observer's estimate Delta_hat ``(n, 3)`` to a body force tau ``(n, 3)``; see
:class:`~usv_mj.controllers.common.Controller`. Each kind registers its spec and builder in
:data:`usv_mj.registry.CONTROLLERS` (kinds ``ftfism``, ``backstepping``, ``tsm``, ``pid``,
``open_loop``); build one with ``CONTROLLERS.build(CONTROLLERS.parse(table, where), dt=, params=, n=)``.
"""
from __future__ import annotations

from usv_mj.controllers.backstepping import Backstepping, BacksteppingGains, BacksteppingSpec
from usv_mj.controllers.common import Controller, SaturationSpec, TrackingSpec, sig
from usv_mj.controllers.ftfism import FTFISM, FTFISMGains, FTFISMSpec
from usv_mj.controllers.open_loop import OpenLoop, OpenLoopSpec
from usv_mj.controllers.pid import PID, PIDGains, PIDSpec
from usv_mj.controllers.tsm import TSM, TSMGains, TSMSpec
from usv_mj.registry import CONTROLLERS

__all__ = ["Controller", "SaturationSpec", "TrackingSpec", "FTFISM", "FTFISMSpec", "FTFISMGains", "Backstepping",
           "BacksteppingSpec", "BacksteppingGains", "TSM", "TSMSpec", "TSMGains", "PID", "PIDSpec", "PIDGains",
           "OpenLoop", "OpenLoopSpec", "make_controller", "CONTROLLER_KINDS", "sig"]


def make_controller(spec: dict, *, dt: float, params, n: int) -> Controller:
    """The law of a table ``{"kind": ..., <field>: value, ...}`` (fields: the kind's spec)."""
    # shim: removed when the composition root lands
    return CONTROLLERS.build(CONTROLLERS.parse(spec, "controller"), dt=dt, params=params, n=n)


def __getattr__(name):
    if name == "CONTROLLER_KINDS":  # shim: removed when the composition root lands (sweep.py reads it)
        return tuple(CONTROLLERS.names())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
