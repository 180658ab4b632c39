"""The two runs the logging benchmarks compare, and their timer (``bench/run_all.py``,
``bench_logcost.py``, ``profile_logging.py``, ``bench_contacts.py``); a run's records written by the
recorder alone (``bench_records.py``, ``bench_compression.py``)."""
from __future__ import annotations

import time
from pathlib import Path

from usv_mj import run as usv_run
from usv_mj.recording.recorder import Recorder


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


def write_records(path: Path, names, arrays: dict, block: int = 49) -> None:
    """A run's records (``Simulation.run().arrays``) written to ``path`` by the recorder without its
    writer thread, ``block`` log instants per call, as the compiled loops hand them over."""
    t, fields = arrays["t"], {k: v for k, v in arrays.items() if k != "t"}
    rec = Recorder(path, vessels=names, background=False)
    for s in range(0, len(t), block):
        rec.write_block(t[s:s + block], {k: v[s:s + block] for k, v in fields.items()})
    rec.close()
