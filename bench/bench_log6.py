"""What the recorder costs its caller for the records of a real run: the per-record reference
encoder (``bulk=False``) against the bulk encoder on its writer thread, for 6-DOF, mixed and
sea scenarios.

    python bench/bench_log6.py [--seconds 2] [--repeats 15] [--scenarios ...]

Each scenario runs once to capture its records (``Simulation.run``'s recorder calls, at its own
``log_rate``); then the same records are written to MCAP by a fresh recorder (opened, fed, closed;
the sea's ``/sea/components`` and ``/sea/surface`` through ``usv_mj.recording.sea.log_sea`` as
``usv_mj.run.record`` does), wall clock, best of ``--repeats``, interleaved. Beside them the
scenario's own ``Simulation.run`` without a recorder (``full``), measured in the same loop, so
that each logging cost reads as a fraction of the run it is added to.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from usv_mj.recording import Recorder, sea  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

SCENARIOS = ("otter_step", "otter_heading_autopilot", "mixed_fleet", "paper_fig10_12_tsm_realistic",
             "station_keeping_storm")


class _Capture:
    def __init__(self):
        self.records = []

    def write_state(self, t, record):
        self.records.append((t, {k: np.array(v) for k, v in record.items()}))


def _write(sim, records, path: Path, **options) -> None:
    with Recorder(path, vessels=sim.names, **options) as rec:
        log = sea.log_sea(rec, sim)
        for t, record in records:
            log.write_state(t, record)
        rec.set_end("completed")


def measure(name: str, seconds: float, repeats: int, tmp: Path) -> dict:
    sim = Simulation(load(name).with_simulation(duration=seconds))
    capture = _Capture()
    sim.run(recorder=capture)
    for bulk in (False, True):
        _write(sim, capture.records, tmp / "warm.mcap", bulk=bulk)  # numba caches, imports

    def full():
        sim.reset()
        sim.run()
    runs = {"full": full,
            "reference": lambda: _write(sim, capture.records, tmp / "ref.mcap", bulk=False),
            "bulk": lambda: _write(sim, capture.records, tmp / "bulk.mcap")}
    best = dict.fromkeys(runs, np.inf)
    for _ in range(repeats):
        for key, fn in runs.items():
            start = time.perf_counter()
            fn()
            best[key] = min(best[key], time.perf_counter() - start)
    return {"name": name, "records": len(capture.records), **best}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--scenarios", nargs="*", default=SCENARIOS)
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
          f"{args.seconds:g} s simulated, wall clock, best of {args.repeats}")
    print(f"{'scenario':30s} {'records':>7} {'full ms':>8} {'reference ms':>12} {'bulk ms':>8} "
          f"{'reference/full':>14} {'bulk/full':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            r = measure(name, args.seconds, args.repeats, Path(tmp))
            print(f"{name:30s} {r['records']:7d} {r['full'] * 1e3:8.1f} {r['reference'] * 1e3:12.2f} "
                  f"{r['bulk'] * 1e3:8.2f} {r['reference'] / r['full']:14.1%} {r['bulk'] / r['full']:9.1%}")
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
