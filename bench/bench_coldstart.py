"""One new process: import, build and a 1 s ``Simulation.run`` of a scenario, timed apart.

    python bench/bench_coldstart.py SCENARIO

Run it twice: the first process of a (observer, controller) kernel pair compiles the compiled
loops and caches them (usv_mj/fastloop_cache.py; ``USV_MJ_CACHE=$(mktemp -d)`` for a cold
cache), the second loads them. Prints which path ran (plant periods > 0: fastloop_plant).
"""
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
t0 = time.time()
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

t1 = time.time()
sim = Simulation(load(sys.argv[1]))
t2 = time.time()
sim.run(1.0)
t3 = time.time()
print(f"{sys.argv[1]}: import {t1 - t0:.2f} s, build {t2 - t1:.2f} s, 1 s run {t3 - t2:.2f} s, "
      f"plant periods {getattr(sim, 'plant_periods', 0)}")
