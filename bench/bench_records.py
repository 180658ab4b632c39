"""What a log record costs beside the physics, in one run (the README's "What limits it" numbers).

    python bench/bench_records.py [--scenario paper_fig10_12_tsm] [--seconds 10] [--repeats 5]

Prints, best of ``--repeats``:
  * ``mj_forward`` (the true Delta at each log instant) against an RK4 ``mj_step`` of the same model;
  * the recorder's CPU per record without its writer thread (``Recorder.write_block`` of the run's
    history in 49-record blocks, then ``close``: JSON, poses, /tf, zstd), against the bare physics
    of one log period;
  * the Python of ``Simulation.run`` outside the compiled calls, per call and against the run.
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
sys.path.insert(0, str(Path(__file__).resolve().parent))

import mujoco  # noqa: E402

from usv_mj.fastloop_plan import PlantLoop  # noqa: E402
from runs import write_records  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402


def _best(fn, repeats):
    out = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - start)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig10_12_tsm")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    sim = Simulation(load(args.scenario).with_simulation(duration=args.seconds))
    m, d, n = sim.model, sim.data, 2000
    forward = _best(lambda: [mujoco.mj_forward(m, d) for _ in range(n)], args.repeats) / n
    step = _best(lambda: mujoco.mj_step(m, d, nstep=n), args.repeats) / n
    print(f"{args.scenario}: mj_forward {forward * 1e6:.2f} us, mj_step {step * 1e6:.2f} us ({forward / step:.2f} of a step; "
          f"one per {sim.log_every * sim.substeps} steps: {forward / step / (sim.log_every * sim.substeps):+.1%})")

    sim.reset()
    arrays = sim.run().arrays
    t = arrays["t"]
    tmp = Path(tempfile.mkdtemp())

    def write(i=[0]):  # noqa: B006 (a counter for fresh file names)
        i[0] += 1
        write_records(tmp / f"r{i[0]}.mcap", sim.names, arrays)
    write()
    encode = _best(write, args.repeats) / len(t)
    period = step * sim.log_every * sim.substeps
    print(f"recorder without its thread: {encode * 1e6:.1f} us CPU per record of {sim.n} hull(s) "
          f"({encode / period:.0%} of a log period's bare physics, {period * 1e6:.1f} us)")

    calls = {"n": 0, "s": 0.0}
    real = PlantLoop.call

    def timed(self, *a, **k):
        start = time.perf_counter()
        try:
            return real(self, *a, **k)
        finally:
            calls["n"] += 1
            calls["s"] += time.perf_counter() - start
    PlantLoop.call = timed
    try:
        def run():
            sim.reset()
            calls.update(n=0, s=0.0)
            sim.run()
        total = _best(run, 1)
        best_python, count = float("inf"), 0
        for _ in range(args.repeats):
            total = _best(run, 1)
            if total - calls["s"] < best_python:
                best_python, count = total - calls["s"], calls["n"]
    finally:
        PlantLoop.call = real
    print(f"Simulation.run outside the compiled calls: {best_python * 1e3:.2f} ms over {count} calls "
          f"({best_python / max(count, 1) * 1e3:.2f} ms per call, {best_python / total:.1%} of the run)")


if __name__ == "__main__":
    main()
