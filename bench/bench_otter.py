"""The Otter's heading autopilot closed loop against a bare ``mj_step`` of the same model.

In one run: (a) bare ``mj_step`` (RK4, 1 ms) of the Otter's model with the 6-DOF callback
installed and constant propeller commands; (b) the same model with Fossen's heading autopilot at
50 Hz (Fossen's 0.02 s) and the Fossen-frame state copied out at 100 Hz. Prints real-time factors
and their ratio. This drives the plant (``OtterPlant``) directly, not ``Simulation.run``: it is the
floor a compiled 6-DOF loop could reach; ``bench/run_all.py`` measures the bundled Otter scenarios
through ``Simulation.run`` (the Python loop) and prints issue 15's verdicts.
Run: ``PYTHONPATH=. .venv/bin/python bench/bench_otter.py [--seconds 20]``
"""
from __future__ import annotations

import argparse
import math
import time

import mujoco
import numpy as np

from usv_mj import vessels
from usv_mj.controllers.heading_autopilot import HeadingAutopilot, HeadingAutopilotSpec
from usv_mj.coupling6 import OtterPlant


def bare(plant: OtterPlant, seconds: float) -> float:
    plant.data.ctrl[:] = (80.0, 70.0)
    steps = int(round(seconds / plant.model.opt.timestep))
    start = time.perf_counter()
    mujoco.mj_step(plant.model, plant.data, nstep=steps)
    return seconds / (time.perf_counter() - start)


def closed_loop(plant: OtterPlant, seconds: float) -> float:
    otter = vessels.get("otter").hull
    law = HeadingAutopilot(HeadingAutopilotSpec(heading_deg=-30.0), dt=0.02, k_pos=otter.params.k_pos,
                           l1=otter.l1, l2=otter.l2)
    law.reset(0.0)
    log = np.empty((int(seconds * 100) + 1, 12))
    start = time.perf_counter()
    for k in range(int(round(seconds / 0.02))):
        eta, nu = plant.state()
        plant.step(law.update(eta[5], nu[5]), 10)
        log[2 * k] = np.r_[plant.state()]
        plant.step(plant.data.ctrl, 10)
        log[2 * k + 1] = np.r_[plant.state()]
    assert math.isfinite(log[-2, 5])
    return seconds / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    seconds = ap.parse_args().seconds
    definition = vessels.get("otter")
    bare(OtterPlant(definition), 1.0)  # compile
    rtf_bare = bare(OtterPlant(definition), seconds)
    rtf_loop = closed_loop(OtterPlant(definition), seconds)
    print(f"bare mj_step (RK4 1 ms, callback): real-time factor {rtf_bare:.1f}")
    print(f"heading autopilot 50 Hz + state at 100 Hz: real-time factor {rtf_loop:.1f}")
    print(f"cost ratio closed loop / bare: {rtf_bare / rtf_loop:.3f} (issue target <= 1.3)")


if __name__ == "__main__":
    main()
