"""The Otter's heading autopilot closed loop against a bare ``mj_step`` of the same model.

In one run: (a) bare ``mj_step`` (RK4, 1 ms) of the Otter's model (constraint pipeline off, as
``Simulation`` builds a lone hull) with the 6-DOF callback installed and constant propeller
commands; (b) the same model with Fossen's heading autopilot at 50 Hz (Fossen's 0.02 s) and the
Fossen-frame state copied out at 100 Hz. Prints real-time factors and their ratio. This drives the
plant (``OtterPlant``) from a hand-written loop, not ``Simulation.run`` (no logging, no
per-period bookkeeping): what the law and the state copies alone cost; ``bench/run_all.py`` measures the bundled Otter scenarios
through ``Simulation.run`` (the Python loop) and prints issue 15's verdicts.
Run: ``PYTHONPATH=. .venv/bin/python bench/bench_otter.py [--seconds 20] [--repeats 3]``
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
from usv_mj.scene import switch_off_unused


def bare(plant: OtterPlant, seconds: float) -> float:
    plant.data.ctrl[:] = (80.0, 70.0)
    steps = int(round(seconds / plant.model.opt.timestep))
    start = time.perf_counter()
    mujoco.mj_step(plant.model, plant.data, nstep=steps)
    return seconds / (time.perf_counter() - start)


def closed_loop(plant: OtterPlant, seconds: float) -> float:
    otter = vessels.get("otter").hull
    law = HeadingAutopilot(HeadingAutopilotSpec(), heading_deg=-30.0, dt=0.02, k_pos=otter.params.k_pos,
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


def new_plant(definition) -> OtterPlant:
    """The Otter's plant with the constraint pipeline off, as ``Simulation`` builds a lone hull's model
    (``usv_mj.scene.switch_off_unused``), so its bare step is the one ``bench/run_all.py`` measures."""
    plant = OtterPlant(definition)
    switch_off_unused(plant.model)
    return plant


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds; best of each")
    args = ap.parse_args()
    definition = vessels.get("otter")
    bare(new_plant(definition), 1.0)  # compile
    rtf_bare = rtf_loop = 0.0
    for _ in range(args.repeats):
        rtf_bare = max(rtf_bare, bare(new_plant(definition), args.seconds))
        rtf_loop = max(rtf_loop, closed_loop(new_plant(definition), args.seconds))
    print(f"bare mj_step (RK4 1 ms, callback): real-time factor {rtf_bare:.1f}")
    print(f"heading autopilot 50 Hz + state at 100 Hz: real-time factor {rtf_loop:.1f}")
    print(f"cost ratio closed loop / bare: {rtf_bare / rtf_loop:.3f} (issue target <= 1.3; best of {args.repeats})")


if __name__ == "__main__":
    main()
