"""Sweep throughput: runs per second of the paper's single-vessel case, and the sweep's own overhead.

The sweep ``scenarios/sweep_paper_single.toml`` cut to one grid cell (FTFISM + FT-DO), ``--runs``
samples of ``--seconds`` simulated each (default 1,000 x 20 s), run in one go on:
  * ``in-process``: ``--workers 0``, no pool: the reference for the cost of the runs themselves;
  * ``local x1``, ``local x2``: the spawn process pool with 1 and 2 workers;
  * ``ray x2``: a local Ray instance (127.0.0.1, no dashboard) with 2 CPUs, if Ray is installed.
Prints runs/s, the scaling efficiency (throughput / (workers x local-x1 throughput)), and the
per-run overhead of the machinery: (elapsed x workers - sum of the rows' own wall_time) / runs,
which counts the pool or Ray start-up, the workers' imports and JIT cache loads, pickling, idle
workers at the end, and the row writing. The one-time start-up is measured apart (a sweep of one
0.01 s run), and the steady per-run overhead of local x1 is what remains without it. The last
column is the machine's 1-minute load average before and after each configuration: on a shared
machine, other tenants' load shows up as a longer ``run [s]`` and a lower efficiency.
Run: ``python bench/bench_sweep.py [--runs 1000] [--seconds 20] [--no-ray]``
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

from usv_mj import sweep

SWEEP = Path(__file__).resolve().parent.parent / "scenarios" / "sweep_paper_single.toml"


def bench_spec(runs: int, seconds: float) -> sweep.SweepSpec:
    spec = sweep.load_sweep(SWEEP)
    return dataclasses.replace(spec, runs=runs, controllers=spec.controllers[:1], observers=spec.observers[:1],
                               scenario=spec.scenario.with_simulation(duration=seconds,
                                                                     settle_after=min(10.0, seconds / 2)))


def measure(spec, backend: str, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        summary = sweep.run_sweep(spec, Path(tmp) / "out", workers=workers, backend=backend, quiet=True)
        elapsed = time.perf_counter() - started
        _, rows = sweep.read_results(summary.results)
    busy = sum(float(r["wall_time"] or 0.0) for r in rows)
    slots = max(1, workers)
    return {"elapsed": elapsed, "runs": len(rows), "rate": len(rows) / elapsed, "run_s": busy / len(rows),
            "overhead_s": (elapsed * slots - busy) / len(rows), "ok": summary.counts["ok"]}


def startup(backend: str, workers: int) -> float:
    """Seconds to start the pool (or Ray) and warm a worker: a sweep of one 0.01 s run."""
    m = measure(bench_spec(1, 0.01), backend, workers)
    return m["elapsed"] - m["run_s"]


def machine_ceiling(n: int = 6 * 10**7) -> float:
    """The machine's own 2-process efficiency now: a pure-Python loop alone vs two at once
    (1.0 on two free cores; less when other tenants share them)."""
    import subprocess
    import sys
    cmd = [sys.executable, "-c", f"sum(range({n}))"]
    started = time.perf_counter()
    subprocess.run(cmd, check=True)
    one = time.perf_counter() - started
    started = time.perf_counter()
    for proc in [subprocess.Popen(cmd) for _ in range(2)]:
        proc.wait()
    return one / (time.perf_counter() - started)   # (2 jobs / t_two) / (2 x 1 job / t_one)


def bookkeeping(spec, repeats: int = 2000) -> float:
    """Seconds per row of the sweep's own per-run work, without the run: drawing the varied values,
    the row and its rerun command, pickling it back from the worker, writing and flushing it."""
    import pickle
    item = sweep.plan(spec)[0]
    row = sweep.run_one(spec, item)
    with tempfile.TemporaryDirectory() as tmp:
        writer = sweep.ResultsWriter(Path(tmp) / "r.csv", sweep.columns(spec), append=False)
        started = time.perf_counter()
        for _ in range(repeats):
            sweep.draw(spec, item.seed)
            sweep.rerun_command(spec, item, "DIR")
            writer.write(pickle.loads(pickle.dumps(row)))
        elapsed = time.perf_counter() - started
        writer.close()
    return elapsed / repeats


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--no-ray", action="store_true")
    args = p.parse_args()
    spec = bench_spec(args.runs, args.seconds)
    configs = [("in-process", "local", 0), ("local x1", "local", 1), ("local x2", "local", 2)]
    if not args.no_ray:
        try:
            import ray  # noqa: F401
            configs.append(("ray x2", "ray", 2))
        except ImportError:
            print("ray: not installed, skipped")
    print(f"{args.runs} runs of {SWEEP.name} (ftfism + ftdo), {args.seconds:g} s simulated each")
    print(f"{'config':<12} {'elapsed [s]':>11} {'runs/s':>8} {'run [s]':>8} {'overhead/run [s]':>17} "
          f"{'efficiency':>10} {'ok':>5} {'load avg':>9}")
    base = None
    for label, backend, workers in configs:
        load0 = os.getloadavg()[0]
        m = measure(spec, backend, workers)
        if label == "local x1":
            base = m
        eff = m["rate"] / (max(1, workers) * base["rate"]) if base and workers else float("nan")
        print(f"{label:<12} {m['elapsed']:11.1f} {m['rate']:8.3f} {m['run_s']:8.3f} {m['overhead_s']:17.4f} "
              f"{eff:10.2f} {m['ok']:5d} {load0:4.1f}-{os.getloadavg()[0]:<4.1f}", flush=True)
    start = {label: startup(backend, workers) for label, backend, workers in configs[1:]}
    print("start-up (pool/Ray + worker imports + warm-up) [s]: "
          + ", ".join(f"{k} {v:.1f}" for k, v in start.items()))
    print(f"machine ceiling: two CPU-bound processes at once run at {machine_ceiling():.2f} efficiency")
    print(f"bookkeeping per row (draw, command, pickle, csv write + flush): {bookkeeping(spec) * 1e6:.0f} us")
    steady = (base["elapsed"] - start["local x1"]) / base["runs"] - base["run_s"]
    print(f"local x1 steady overhead per run (start-up removed): {steady * 1e3:.1f} ms "
          f"= {100 * steady / base['run_s']:.2f} % of a run")


if __name__ == "__main__":
    main()
