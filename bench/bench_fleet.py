"""Fleet speed: cost per vessel-step of the full closed loop beside bare ``mj_step``, in one run.

For N = 1, 3, 10, 30, 100 CyberShip II in a grid formation (4 m spacing, world frame) behind a
leader on a 0.5 m/s line, every vessel with its own FT-DO and FTFISM-TTC and the paper's follower
disturbance, 1 ms RK4 step, control at 1 kHz:

  * ``loop``:  ``Simulation.run`` with MCAP logging at 100 Hz through ``usv_mj.recording.Recorder``;
  * ``hydro``: ``mujoco.mj_step(model, data, nstep=K)`` of the same ``Simulation``'s model with the
    compiled hydrodynamic callback (the physics alone, no control, no logging);
  * ``bare``:  the same ``mj_step`` with no callback (rigid bodies and contacts only).

Prints microseconds per vessel-step and the ratios loop/hydro, loop/bare, hydro/bare. Timings
belong here, never in tests. Run: ``.venv/bin/python bench/bench_fleet.py [--seconds 4]``
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from usv_mj.formation import shape_offsets
from usv_mj.recording import Recorder
from usv_mj.scenario import parse
from usv_mj.sim import Simulation

SIZES = (1, 3, 10, 30, 100)
_SPEED = 0.5    # m/s
_SPACING = 4.0  # m


def scenario_text(n: int, duration: float) -> str:
    """A grid of n vessels (leader + n - 1 followers), each starting at rest in its slot."""
    slots = np.vstack([[0.0, 0.0], shape_offsets("grid", n - 1, _SPACING)])
    common = ('observer = { kind = "ftdo" }\ncontroller = { kind = "ftfism" }\n'
              'disturbance = { kind = "paper_follower" }\n')
    vessels = []
    for i, (x, y) in enumerate(slots):
        ref = (f'reference = {{ kind = "line", start = [0.0, 0.0], heading = 0.0, speed = {_SPEED} }}\n'
               if i == 0 else "")
        vessels.append(f'[[vessels]]\nname = "usv{i}"\neta0 = [{x}, {y}, 0.0]\n{ref}{common}')
    formation = ('[formation]\nleader = "usv0"\nshape = "grid"\n'
                 f'spacing = {_SPACING}\nframe = "world"\n\n') if n > 1 else ""
    return (f"[simulation]\nduration = {duration}\ntimestep = 0.001\nlog_rate = 100.0\n\n"
            + formation + "\n".join(vessels))


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def best_of(fn, repeats: int) -> float:
    return min(_timed(fn) for _ in range(repeats))


def measure(n: int, seconds: float, repeats: int) -> dict:
    sim = Simulation(parse(scenario_text(n, seconds), f"bench_fleet{n}.toml"))
    with tempfile.TemporaryDirectory() as tmp:
        def loop():
            sim.reset()
            with Recorder(Path(tmp) / "run.mcap", vessels=sim.names) as rec:
                result = sim.run(seconds, recorder=rec)
            assert result.diverged is None and not sim.contacts.events
        loop_wall = best_of(loop, repeats)
    m, d = sim.model, sim.data
    steps = int(round(seconds / m.opt.timestep))
    sim.reset()
    hydro = best_of(lambda: mujoco.mj_step(m, d, nstep=steps), repeats)
    sim.coupling.close()  # deregisters the hydrodynamic callback
    sim.reset()
    bare = best_of(lambda: mujoco.mj_step(m, d, nstep=steps), repeats)
    per = 1e6 / (steps * n)
    return {"n": n, "loop": loop_wall * per, "hydro": hydro * per, "bare": bare * per}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="simulated seconds at N <= 10 "
                        "(N = 30: half, N = 100: a quarter)")
    parser.add_argument("--repeats", type=int, default=2, help="best of this many")
    args = parser.parse_args()
    print(f"FT-DO + FTFISM + MCAP at 100 Hz, RK4, 1 ms step, control 1 kHz, best of {args.repeats}; "
          f"MuJoCo {mujoco.__version__}")
    print(f"{'N':>4} {'loop us/vs':>11} {'hydro us/vs':>12} {'bare us/vs':>11} "
          f"{'loop/hydro':>10} {'loop/bare':>10} {'hydro/bare':>10}")
    for n in SIZES:
        seconds = args.seconds if n <= 10 else args.seconds / (2 if n <= 30 else 4)
        r = measure(n, seconds, args.repeats)
        print(f"{n:>4} {r['loop']:>11.2f} {r['hydro']:>12.2f} {r['bare']:>11.2f} "
              f"{r['loop'] / r['hydro']:>10.2f} {r['loop'] / r['bare']:>10.2f} {r['hydro'] / r['bare']:>10.2f}",
              flush=True)
    print("us/vs: microseconds per vessel-step (one 1 ms physics step of one vessel)")


if __name__ == "__main__":
    main()
