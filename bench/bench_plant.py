"""The compiled plant loop against the Python loop it replaces, side by side in one process.

    python bench/bench_plant.py [--seconds 2] [--repeats 5] [scenario ...]

For each scenario (default: those the compiled plant loop covers: thrusters, sensors, current,
wind, waves), interleaved, best of ``--repeats``: ``Simulation.run`` with the compiled loops
(``compiled``), the same with ``compiled=False`` (``python``: every control period in Python, what
these scenarios ran before usv_mj/fastloop_plant.py) and a bare ``mj_step(nstep=...)`` of the same
model and data (``bare``); prints each against bare and the speed-up, and which path ran.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

DEFAULT = ("paper_fig07_09_backstepping_realistic", "paper_fig10_12_tsm_realistic", "station_keeping_storm",
           "station_keeping_storm_antiwindup")


def _wall(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def row(name: str, seconds: float, repeats: int) -> dict:
    base = load(name).with_simulation(duration=seconds)
    sims = {"compiled": Simulation(base), "python": Simulation(base, compiled=False)}
    for sim in sims.values():
        sim.run(0.1)  # numba kernels (from the disk cache when warm), reference tables
    steps = int(round(seconds / sims["python"].timestep))
    best = dict.fromkeys(("compiled", "python", "bare", "reset"), np.inf)
    for _ in range(repeats):
        for key, sim in sims.items():
            best[key] = min(best[key], _wall(lambda s=sim: (s.reset(), s.run())))
        sim = sims["python"]
        best["bare"] = min(best["bare"], _wall(lambda: (sim.reset(), mujoco.mj_step(sim.model, sim.data, nstep=steps))))
        best["reset"] = min(best["reset"], _wall(sim.reset))
    compiled = sims["compiled"]
    path = type(compiled._compiled_block()).__name__
    return {"name": name, "path": path, **{k: best[k] - best["reset"] for k in ("compiled", "python", "bare")}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=DEFAULT)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"MuJoCo {mujoco.__version__}, load {os.getloadavg()[0]:.1f}, {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC;"
          f" {args.seconds:g} s runs, best of {args.repeats}, interleaved")
    print(f"{'scenario':40s} {'path':>10} {'python/bare':>11} {'compiled/bare':>13} {'speed-up':>8}")
    for name in args.scenarios:
        r = row(name, args.seconds, args.repeats)
        print(f"{r['name']:40s} {r['path']:>10} {r['python'] / r['bare']:11.2f} {r['compiled'] / r['bare']:13.2f} "
              f"{r['python'] / r['compiled']:7.2f}x")


if __name__ == "__main__":
    main()
