"""Where a logged run's time goes, per log record: what logging adds to a bundled scenario.

    python bench/profile_logging.py [scenario ...] [--seconds 10] [--repeats 3] [--reference]

For each scenario (default: paper_fig10_12_tsm, paper_fig13_15_formation, fleet_grid100):
``Simulation.run`` without a recorder (``full``) and ``usv_mj.run.record`` into a temp dir
(``logged``), interleaved, best of ``--repeats``, wall, process CPU and main-thread CPU time
(what the wall time would be with a free core for the recorder's writer thread); then one more logged
run with a per-stage timer (wall time inside each stage, us per log record): the finite check
(``run.FiniteRecords``), the recorder's per-record copy (``StateBlocks.add``), the bulk encoder
(``StateBlocks.encode``), the MCAP writer's bookkeeping (``add_encoded``), chunk compression and
writes (``_finalize_chunk``), and the history/record building of ``Simulation.log_record``.
``--reference`` logs through the per-record Python encoder (``Recorder(bulk=False)``).
"""
from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import importlib  # noqa: E402

from runs import full_and_logged  # noqa: E402
from usv_mj import run as usv_run  # noqa: E402
from usv_mj.recording import mcap_writer, recorder  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

DEFAULT = ("paper_fig10_12_tsm", "paper_fig13_15_formation", "fleet_grid100")
try:  # absent from trees older than the bulk encoder: their stages are left out
    blocks = importlib.import_module("usv_mj.recording.blocks")
except ImportError:
    blocks = None
STAGES = {"finite check + recorder": (usv_run.FiniteRecords, "write_state"),
          "  copy into the block": (getattr(blocks, "StateBlocks", None), "add"),
          "  bulk encode": (getattr(blocks, "StateBlocks", None), "encode"),
          "  writer bookkeeping": (mcap_writer.FastWriter, "add_encoded"),
          "  compress + write chunks": (mcap_writer.FastWriter, "_finalize_chunk"),
          "  reference encoder (per record)": (recorder.Recorder, "_write_one"),
          "  Recorder.write_state (all of it, old trees)": (recorder.Recorder, "write_state"),
          "sim: log_record (Delta, fields)": (Simulation, "log_record")}
STAGES = {k: v for k, v in STAGES.items() if v[0] is not None and hasattr(v[0], v[1])}


def _timed(totals: dict, key: str, fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - start
    return wrapper


def _stages(run) -> dict[str, float]:
    totals: dict[str, float] = {}
    saved = [(cls, name, getattr(cls, name)) for cls, name in STAGES.values()]
    for key, (cls, name) in STAGES.items():
        setattr(cls, name, _timed(totals, key, getattr(cls, name)))
    try:
        run()
    finally:
        for cls, name, fn in saved:
            setattr(cls, name, fn)
    return totals


def profile(name: str, seconds: float, repeats: int, reference: bool, tmp: Path) -> None:
    base = load(name)
    sim_s = seconds if len(base.vessels) < 50 else seconds / 10
    sim = Simulation(base.with_simulation(duration=sim_s))
    sim.run(min(sim_s, 0.1))
    init = recorder.Recorder.__init__
    if reference:
        recorder.Recorder.__init__ = functools.partialmethod(init, bulk=False)
    extra = "" if blocks is not None else " (a tree without the bulk encoder)"

    full, logged = full_and_logged(sim, tmp / f"{name}.mcap")
    logged()  # compiles / loads the encoder
    best = {k: [float("inf")] * 3 for k in ("full", "logged")}
    for _ in range(repeats):
        for key, fn in (("full", full), ("logged", logged)):
            w, c, m = time.perf_counter(), time.process_time(), time.thread_time()
            fn()
            w, c, m = time.perf_counter() - w, time.process_time() - c, time.thread_time() - m
            best[key] = [min(b, x) for b, x in zip(best[key], (w, c, m))]
    records = int(round(sim_s * base.simulation.log_rate)) + 1
    totals = _stages(logged)
    recorder.Recorder.__init__ = init
    (fw, fc, fm), (lw, lc, lm) = best["full"], best["logged"]
    print(f"\n{name}: {len(base.vessels)} hulls, {sim_s:g} s, {records} records"
          f"{' (reference encoder)' if reference else ''}{extra}")
    print(f"  full {fw:.3f} s wall {fc:.3f} s cpu; logged {lw:.3f} s wall {lc:.3f} s cpu; logging adds "
          f"{lw / fw - 1:+.1%} wall, {lc / fc - 1:+.1%} process cpu, {lm / fm - 1:+.1%} main-thread cpu; "
          f"{(lc - fc) / records * 1e6:.1f} us process cpu per record")
    for key, total in totals.items():
        print(f"  {key:34s} {total / records * 1e6:9.1f} us/record")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=DEFAULT)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--reference", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            profile(name, args.seconds, args.repeats, args.reference, Path(tmp))


if __name__ == "__main__":
    main()
