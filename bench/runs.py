"""The two runs the logging benchmarks compare, and their timer (``bench/run_all.py``,
``bench_logcost.py``, ``profile_logging.py``, ``bench_contacts.py``)."""
from __future__ import annotations

import time
from pathlib import Path

from usv_mj import run as usv_run


def wall(fn) -> float:
    """Wall-clock seconds of ``fn()``."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def full_and_logged(sim, path: Path):
    """``(full, logged)``: ``sim`` run from a reset without a recorder, and the same run logged to
    ``path`` through ``usv_mj.run.record`` (as ``usv-mj run`` logs it)."""
    def full():
        sim.reset()
        sim.run()

    def logged():
        sim.reset()
        usv_run.record(sim, path, {"bench": True})
    return full, logged
