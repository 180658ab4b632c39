"""Core simulator speed: simulated seconds per wall second, open loop, 1 ms RK4 step.

For 1, 3, 10 and 100 hulls, in one run on this machine:
  * ``bare``:  ``mj_step`` of the same compiled model with the hydrodynamics deregistered;
  * ``hydro``: the same ``mj_step`` with the compiled hydrodynamic callback (4 RK4 stages);
  * ``sim``:   the full ``Simulation.run`` of an open-loop scenario with MCAP logging at 100 Hz.
Prints real-time factors, the ratios to bare, and the hydrodynamics' cost per hull-step.
Run: ``.venv/bin/python bench/bench_core.py [--seconds 10]``
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco

from usv_mj.recording import Recorder
from usv_mj.scenario import parse
from usv_mj.sim import Simulation

FOSSEN_PVS_US_PER_STEP = 77.0  # quoted in issue 2 for its Otter model (not measured here)


def scenario_text(n: int, duration: float) -> str:
    vessels = "\n".join(
        f'[[vessels]]\nname = "usv{i}"\neta0 = [{4.0 * (i % 10)}, {4.0 * (i // 10)}, 0.0]\n'
        f'controller = {{ kind = "open_loop", tau = [2.0, 0.5, 0.3] }}\n' for i in range(n))
    return f"[simulation]\nduration = {duration}\ntimestep = 0.001\nlog_rate = 100.0\n\n{vessels}"


def best_of(fn, repeats=3) -> float:
    return min(_timed(fn) for _ in range(repeats))


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def measure(n: int, seconds: float) -> dict:
    sim = Simulation(parse(scenario_text(n, seconds), f"bench{n}.toml"))
    m, d = sim.model, sim.data
    steps = int(round(seconds / m.opt.timestep))
    hydro = best_of(lambda: mujoco.mj_step(m, d, nstep=steps))
    with tempfile.TemporaryDirectory() as tmp:
        def full():
            sim.reset()
            with Recorder(Path(tmp) / "run.mcap", vessels=sim.names) as rec:
                sim.run(seconds, recorder=rec)
        full_wall = best_of(full)
    sim.coupling.close()
    bare = best_of(lambda: mujoco.mj_step(m, d, nstep=steps))
    return {"n": n, "bare": bare, "hydro": hydro, "sim": full_wall, "steps": steps}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per measurement")
    args = parser.parse_args()
    print(f"open loop, RK4, 1 ms step, {args.seconds:g} s simulated, best of 3; MuJoCo {mujoco.__version__}")
    print(f"{'hulls':>5} {'bare RTF':>9} {'hydro RTF':>9} {'sim RTF':>8} {'sim/bare':>8} "
          f"{'hydro-bare us/hull-step':>24} {'sim us/step':>11} {'PVS/sim':>8}")
    for n in (1, 3, 10, 100):
        seconds = args.seconds if n < 100 else args.seconds / 5
        r = measure(n, seconds)
        rtf = lambda wall: seconds / wall  # noqa: E731
        extra = (r["hydro"] - r["bare"]) / r["steps"] / n * 1e6
        per_step = r["sim"] / r["steps"] * 1e6
        print(f"{n:>5} {rtf(r['bare']):>9.1f} {rtf(r['hydro']):>9.1f} {rtf(r['sim']):>8.1f} "
              f"{r['sim'] / r['bare']:>8.2f} {extra:>24.3f} {per_step:>11.2f} "
              f"{FOSSEN_PVS_US_PER_STEP / per_step if n == 1 else float('nan'):>8.1f}")


if __name__ == "__main__":
    main()
