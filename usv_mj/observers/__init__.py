"""Disturbance observers: estimates of the lumped disturbance Delta [units of eta''].

Kinds (each registers its spec and builder in :data:`usv_mj.registry.OBSERVERS`; see
docs/paper.md, "FT-DO", and :mod:`usv_mj.observers.common` for the plant and Phi of eq. 16):

* ``ftdo`` -- buildable fixed-time observer (measured eta, nu and the applied tau only),
  :mod:`usv_mj.observers.ftdo`, :class:`FTDOSpec` (default gains).
* ``ftdo_paper`` -- the same observer with Table 2's gains and gamma = 0, :class:`FTDOPaperSpec`.
* ``ftdo_oracle`` -- eqs. 17-19 as printed, fed the TRUE Delta (reproduction only),
  :mod:`usv_mj.observers.oracle`, :class:`FTDOOracleSpec`.
* ``eso`` -- linear extended state observer on x2, :mod:`usv_mj.observers.eso`, :class:`ESOSpec`.
* ``none`` -- Delta_hat = 0, :mod:`usv_mj.observers.none`, :class:`NoObserverSpec`.
"""
from __future__ import annotations

from usv_mj.observers.common import Observer, injection, lumped_disturbance
from usv_mj.observers.eso import ESO, ESOGains, ESOSpec
from usv_mj.observers.ftdo import FTDO, FTDOGains, FTDOPaperSpec, FTDOSpec
from usv_mj.observers.none import NoObserver, NoObserverSpec
from usv_mj.observers.oracle import FTDOOracle, FTDOOracleSpec

__all__ = ["Observer", "FTDO", "FTDOSpec", "FTDOPaperSpec", "FTDOGains", "FTDOOracle", "FTDOOracleSpec", "ESO",
           "ESOSpec", "ESOGains", "NoObserver", "NoObserverSpec", "lumped_disturbance", "injection"]
