"""What logging adds to 6-DOF, mixed and sea scenarios, and what the recorder costs its caller for
a run's records: the per-record reference encoder (``bulk=False``) against the bulk encoder.

    python bench/bench_log6.py [--seconds 2] [--repeats 15] [--scenarios ...]

Per scenario, interleaved, best of ``--repeats``, each on two clocks (wall; process CPU time, both
threads, which other jobs on a shared machine inflate less): ``full`` = ``Simulation.run`` without
a recorder; ``logged`` = the run logged through ``usv_mj.run.record`` (as ``bench/run_all.py``);
``reference`` / ``bulk`` = the run's records (captured once, at its own ``log_rate``) written to
MCAP by a fresh recorder, opened, fed and closed, the sea's channels through
``usv_mj.recording.sea.log_sea`` as ``run.record`` does. "adds" = logged / full - 1; the last
two columns read each recorder's cost as a fraction of ``full``.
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

from usv_mj import run as usv_run  # noqa: E402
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

    def logged():
        sim.reset()
        usv_run.record(sim, tmp / "logged.mcap", {"bench": True})
    runs = {"full": full, "logged": logged,
            "reference": lambda: _write(sim, capture.records, tmp / "ref.mcap", bulk=False),
            "bulk": lambda: _write(sim, capture.records, tmp / "bulk.mcap")}
    logged()
    best = {(key, clock): np.inf for key in runs for clock in ("wall", "cpu")}
    for _ in range(repeats):
        for key, fn in runs.items():
            wall, cpu = time.perf_counter(), time.process_time()
            fn()
            best[key, "cpu"] = min(best[key, "cpu"], time.process_time() - cpu)
            best[key, "wall"] = min(best[key, "wall"], time.perf_counter() - wall)
    return {"name": name, "records": len(capture.records), **best}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--scenarios", nargs="*", default=SCENARIOS)
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
          f"{args.seconds:g} s simulated, best of {args.repeats} on each clock")
    print(f"{'scenario':30s} {'clock':>5} {'records':>7} {'full ms':>8} {'logged ms':>9} {'adds':>7} "
          f"{'reference ms':>12} {'bulk ms':>8} {'reference/full':>14} {'bulk/full':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            r = measure(name, args.seconds, args.repeats, Path(tmp))
            for clock in ("wall", "cpu"):
                f, g, ref, bulk = (r[key, clock] for key in ("full", "logged", "reference", "bulk"))
                print(f"{name:30s} {clock:>5} {r['records']:7d} {f * 1e3:8.1f} {g * 1e3:9.1f} {g / f - 1:+7.1%} "
                      f"{ref * 1e3:12.2f} {bulk * 1e3:8.2f} {ref / f:14.1%} {bulk / f:9.1%}")
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
