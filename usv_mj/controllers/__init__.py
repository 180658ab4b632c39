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

__all__ = ["Controller", "SaturationSpec", "TrackingSpec", "FTFISM", "FTFISMSpec", "FTFISMGains", "Backstepping",
           "BacksteppingSpec", "BacksteppingGains", "TSM", "TSMSpec", "TSMGains", "PID", "PIDSpec", "PIDGains",
           "OpenLoop", "OpenLoopSpec", "sig"]
