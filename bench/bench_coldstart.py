"""One new process: import, build and a 1 s ``Simulation.run`` of a scenario, timed apart.

    python bench/bench_coldstart.py SCENARIO

Run it twice: the first process of a (observer, controller) kernel pair compiles the compiled
loops and caches them (usv_mj/fastloop_cache.py; ``USV_MJ_CACHE=$(mktemp -d)`` for a cold
cache), the second loads them. Prints which path ran (plant periods > 0: fastloop_plant), and
each phase's wall and process (CPU) time: on a loaded machine the CPU time is the honest figure.
This is the library's path (no ``usv_mj.cli.startup``: see ``bench/profile_coldstart.py`` for
the command line's phases).
"""
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
t0, c0 = time.time(), time.process_time()
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

t1, c1 = time.time(), time.process_time()
sim = Simulation(load(sys.argv[1]))
t2, c2 = time.time(), time.process_time()
sim.run(1.0)
t3, c3 = time.time(), time.process_time()
print(f"{sys.argv[1]}: import {t1 - t0:.2f} s, build {t2 - t1:.2f} s, 1 s run {t3 - t2:.2f} s (wall); "
      f"CPU import {c1 - c0:.2f} s, build {c2 - c1:.2f} s, 1 s run {c3 - c2:.2f} s; "
      f"plant periods {getattr(sim, 'plant_periods', 0)}")
