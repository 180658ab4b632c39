"""What MuJoCo's actuator transmissions cost in a bare step, by fleet size.

    python bench/bench_transmission.py [--scenarios NAME ...]

Every planar hull's actuators (``tau_x``, ``tau_y``, ``tau_n``, or its thrusters) act through a
site (``usv_mj/vessel_mjcf.py``), so that the force turns with the hull. For a site transmission
MuJoCo computes the site's dense Jacobian (3 x nv, twice) and the moment over every dof: O(nv)
per actuator, O(hulls^2) per ``mj_transmission``, which runs at each of RK4's four stages. Printed
per scenario: the bare RK4 step per hull-step and one ``mj_transmission`` per hull (process CPU
time, the model ``Simulation`` builds, its first control applied), and the four calls' share of
the step. Not fixed here: a transmission that scales (e.g. the hull's wrench applied in the
hydrodynamic callback) changes how the force is summed, so every digest.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

DEFAULT = ("paper_fig10_12_tsm", "paper_fig13_15_formation", "fleet_v25", "fleet_grid100")


def row(name: str) -> str:
    sim = Simulation(load(name))
    m, d = sim.model, sim.data
    sim.step_control(0.0)
    mujoco.mj_forward(m, d)
    reps = max(40, 40000 // sim.n)
    best_trn = best_step = float("inf")
    for _ in range(3):
        start = time.process_time()
        for _ in range(reps):
            mujoco.mj_transmission(m, d)
        best_trn = min(best_trn, (time.process_time() - start) / reps)
        steps = reps // 4 + 1
        start = time.process_time()
        mujoco.mj_step(m, d, nstep=steps)
        best_step = min(best_step, (time.process_time() - start) / steps)
    return (f"{name:28s} {sim.n:5d} {m.nu:4d} {m.nv:4d} {best_step / sim.n * 1e6:10.2f} "
            f"{best_trn / sim.n * 1e6:12.2f} {4 * best_trn / best_step:9.0%}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="*", default=DEFAULT)
    args = parser.parse_args(argv)
    print(f"MuJoCo {mujoco.__version__}; process CPU time, best of 3; us per hull")
    print(f"{'scenario':28s} {'hulls':>5} {'nu':>4} {'nv':>4} {'RK4 step':>10} {'transmission':>12} {'x4 share':>9}")
    for name in args.scenarios:
        print(row(name))


if __name__ == "__main__":
    main()
