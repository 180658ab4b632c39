"""What MuJoCo's actuator transmissions cost in a bare step, by fleet size, with and without them.

    python bench/bench_transmission.py [--scenarios NAME ...]

A planar hull's actuators (``tau_x``, ``tau_y``, ``tau_n``, or its thrusters) are defined on sites
(``usv_mj/vessel_mjcf.py``) so that the force turns with the hull. For a site transmission MuJoCo
computes the site's dense Jacobians (3 x nv, twice) and a moment over every dof: O(nv) per
actuator, O(hulls^2) per ``mj_transmission``, which runs at each of RK4's four stages. Since
2026-12-24 usv_mj measures B from that transmission once and then takes it away
(``usv_mj/hull_actuators.py``); the callback applies B ctrl. Printed per scenario, process CPU
time, best of 3, the model ``Simulation`` builds with its first control: the bare RK4 step per
hull-step and one ``mj_transmission`` per hull, ``site`` with the sites' transmission kept (the
model as it was before: built with ``no_transmission`` skipped, timing only, since the callback
then leaves tau out) and ``none`` as usv_mj runs it.
"""
from __future__ import annotations

import argparse
import os
import time
from unittest import mock

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from usv_mj import coupling  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

DEFAULT = ("paper_fig10_12_tsm", "paper_fig13_15_formation", "fleet_v25", "fleet_grid100")


def cost(sim: Simulation) -> tuple[float, float]:
    """(RK4 step, one mj_transmission) per hull [us], best of 3."""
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
    return best_step / sim.n * 1e6, best_trn / sim.n * 1e6


def row(name: str) -> str:
    scenario = load(name)
    with mock.patch.object(coupling, "no_transmission", lambda *a, **k: None):
        site = cost(Simulation(scenario))
    none = cost(Simulation(scenario))
    return (f"{name:28s} {len(scenario.vessels):5d} {site[0]:10.2f} {site[1]:10.2f} {4 * site[1] / site[0]:7.0%} "
            f"{none[0]:10.2f} {none[1]:10.2f} {none[0] / site[0]:9.2f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="*", default=DEFAULT)
    args = parser.parse_args(argv)
    print(f"MuJoCo {mujoco.__version__}; process CPU time, best of 3; us per hull")
    print(f"{'':28s} {'':5s} {'site transmission':^29s} {'none (usv_mj)':^21s}")
    print(f"{'scenario':28s} {'hulls':>5} {'RK4 step':>10} {'trans.':>10} {'x4':>7} {'RK4 step':>10} {'trans.':>10}"
          f" {'none/site':>9}")
    for name in args.scenarios:
        print(row(name))


if __name__ == "__main__":
    main()
