"""Tracking laws: FTFISM-TTC (the paper), backstepping-TTC, TSM-TTC, PID and open loop.

Each law maps the fleet's state ``(n, 3)``, stacked reference samples ``(n, 3, 3)`` and any
observer's estimate Delta_hat ``(n, 3)`` to a body force tau ``(n, 3)``; see
:class:`~usv_mj.controllers.common.Controller`.
"""
from __future__ import annotations

from usv_mj.controllers.backstepping import Backstepping, BacksteppingGains
from usv_mj.controllers.common import Controller, gains_from_spec, sig
from usv_mj.controllers.ftfism import FTFISM, FTFISMGains
from usv_mj.controllers.pid import PID, OpenLoop, PIDGains
from usv_mj.controllers.tsm import TSM, TSMGains

__all__ = ["Controller", "FTFISM", "FTFISMGains", "Backstepping", "BacksteppingGains", "TSM",
           "TSMGains", "PID", "PIDGains", "OpenLoop", "make_controller", "CONTROLLER_KINDS", "sig"]

_LAWS = {
    "ftfism": (FTFISM, FTFISMGains.paper),
    "backstepping": (Backstepping, BacksteppingGains),
    "tsm": (TSM, TSMGains),
    "pid": (PID, PIDGains),
}
CONTROLLER_KINDS = (*_LAWS, "open_loop")
_COMMON_KEYS = ("tau_max", "wrap_heading")


def make_controller(spec: dict, *, dt: float, params, n: int) -> Controller:
    """A law from ``{"kind": ..., <gain>: value, "tau_max": [X, Y, N], "wrap_heading": bool}``.

    Gains default to the documented presets (FTFISM: Table 2); any gain field may be
    overridden by a key of the same name. ``open_loop`` needs ``"tau"``.
    """
    kind = spec.get("kind")
    if kind not in CONTROLLER_KINDS:
        raise ValueError(f"controller.kind: {kind!r}, expected one of {', '.join(CONTROLLER_KINDS)}")
    common = {k: spec[k] for k in _COMMON_KEYS if k in spec}
    if kind == "open_loop":
        unknown = sorted(set(spec) - {"kind", "tau", "tau_max"})
        if unknown:
            raise ValueError(f"controller.{unknown[0]}: unknown key for open_loop; expected tau, tau_max")
        if "tau" not in spec:
            raise ValueError("controller.tau: missing; open_loop needs a constant body force [X, Y, N]")
        return OpenLoop(spec["tau"], dt=dt, params=params, n=n, tau_max=common.get("tau_max"))
    cls, preset = _LAWS[kind]
    gains = gains_from_spec(preset(), spec, allowed=_COMMON_KEYS, where="controller")
    return cls(gains, dt=dt, params=params, n=n, **common)
