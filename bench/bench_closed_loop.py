"""The paper's single-vessel case (FT-DO + FTFISM, d_leader, T_D2, 1 ms) against two baselines.

In one run: the full ``Simulation.run`` with MCAP logging at 100 Hz; the bare ``mj_step`` of the
same model (no hydrodynamics, no control); and a hand-written ``scipy.integrate.solve_ivp`` loop
of the same plant and laws (one ``solve_ivp`` call per 1 ms control period, tau held), the way
such studies are often scripted. Prints real-time factors and ratios.
Run: ``.venv/bin/python bench/bench_closed_loop.py [--seconds 20]``
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from usv_mj import hydrodynamics as hd, vessels
from usv_mj.registry import CONTROLLERS, OBSERVERS
from usv_mj.environment.analytic import paper_leader
from usv_mj.guidance import PaperTD2
from usv_mj.recording import Recorder
from usv_mj.scenario import load
from usv_mj.sim import Simulation


def solve_ivp_loop(seconds: float, dt: float = 0.001) -> float:
    params = vessels.get("cybership2").hull
    fleet = hd.FleetParams((params,))
    mass = hd.mass_matrix(params)
    dist, ref = paper_leader(), PaperTD2()
    obs = OBSERVERS.build(OBSERVERS.parse({"kind": "ftdo"}, "observer"), dt=dt, params=fleet, n=1)
    ctl = CONTROLLERS.build(CONTROLLERS.parse({"kind": "ftfism"}, "controller"), dt=dt, params=fleet, n=1)
    x = np.array([0.0, 2.0, 0.0, 0.0, 0.0, 0.0])
    obs.reset(0.0, x[None, :3], x[None, 3:])
    ctl.reset(0.0, x[None, :3], x[None, 3:], ref.sample(0.0)[None])
    tau = np.zeros(3)
    start = time.perf_counter()
    for k in range(int(round(seconds / dt))):
        t = k * dt
        dh = obs.update(t, x[None, :3], x[None, 3:], tau[None])
        tau = ctl.compute(t, x[None, :3], x[None, 3:], ref.sample(t)[None], dh)[0]
        sol = solve_ivp(lambda s, y: hd.dynamics(s, y, tau, params, dist.force(s, y[2], mass)),
                        (t, t + dt), x, rtol=1e-8, atol=1e-10)
        x = sol.y[:, -1]
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    seconds = args.seconds
    sim = Simulation(load("paper_fig10_12_tsm"))
    sim.run(0.5)  # compile the kernels
    with tempfile.TemporaryDirectory() as tmp:
        walls = []
        for _ in range(3):
            sim.reset()
            with Recorder(Path(tmp) / "run.mcap", vessels=sim.names) as rec:
                start = time.perf_counter()
                sim.run(seconds, recorder=rec)
                walls.append(time.perf_counter() - start)
    full = min(walls)
    steps = int(round(seconds / sim.timestep))
    sim.coupling.close()
    mujoco.mj_resetData(sim.model, sim.data)
    start = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, nstep=steps)
    bare = time.perf_counter() - start
    ivp_seconds = min(2.0, seconds)
    ivp = solve_ivp_loop(ivp_seconds) * seconds / ivp_seconds
    print(f"paper single vessel, FT-DO + FTFISM, RK4 1 ms, {seconds:g} s simulated, MuJoCo {mujoco.__version__}")
    print(f"  usv-mj closed loop + MCAP logging: {seconds / full:8.1f} x real time  ({full / steps * 1e6:.1f} us/step)")
    print(f"  bare mj_step, same model:          {seconds / bare:8.1f} x real time  ({bare / steps * 1e6:.1f} us/step)")
    print(f"  solve_ivp loop (scipy, same laws): {seconds / ivp:8.2f} x real time  ({ivp / steps * 1e6:.0f} us/step, "
          f"timed over {ivp_seconds:g} s)")
    print(f"  ratios: usv-mj / bare = {full / bare:.2f}; solve_ivp / usv-mj = {ivp / full:.1f}")


if __name__ == "__main__":
    main()
