"""A 6-DOF hull (the Otter) in waves of 250 components against the same hull on flat water.

In one run, interleaved in rounds (the machine is shared): (a) a bare ``mj_step`` (RK4, 1 ms) of
the Otter's model (constraint pipeline off, as ``Simulation`` builds it) with the 6-DOF callback installed and constant propeller commands; (b) the same
hull on flat water with its state read every control period (50 Hz); (c) the same hull in a sea of
250 components (50 frequencies x 5 directions, JONSWAP Hs 0.15 m, Tp 2 s): every control period
``Waves6.force6`` at the current state, written to ``Coupling6.external_force``. Prints the
real-time factors, each round's ratios and their medians (the issue's target: waves <= 1.5x flat
water). This drives the plant and ``Waves6`` directly, not ``Simulation.run``: the cost of the
compiled wrench alone; ``bench/run_all.py`` measures ``otter_waves`` against the same scenario on
flat water through ``Simulation.run`` and prints issue 15's verdict.
Run: ``PYTHONPATH=. .venv/bin/python bench/bench_waves6.py [--seconds 10] [--rounds 3]``
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import mujoco
import numpy as np

from usv_mj import vessels
from usv_mj.coupling6 import OtterPlant
from usv_mj.environment.waves import BoxHull, Waves, WaveSpectrum
from usv_mj.environment.waves6 import Waves6

from bench_otter import new_plant  # noqa: E402  (the Otter's plant as Simulation builds it)

PERIOD, DT, CMD = 0.02, 0.001, (80.0, 70.0)


def bare(plant: OtterPlant, seconds: float) -> float:
    plant.data.ctrl[:] = CMD
    steps = int(round(seconds / DT))
    start = time.perf_counter()
    mujoco.mj_step(plant.model, plant.data, nstep=steps)
    return seconds / (time.perf_counter() - start)


def loop(plant: OtterPlant, seconds: float, sea: Waves6 | None) -> float:
    k = int(round(PERIOD / DT))
    ext = plant.coupling.external_force
    start = time.perf_counter()
    for _ in range(int(round(seconds / PERIOD))):
        eta, nu = plant.state()
        if sea is not None:
            ext[0] = sea.force6(plant.data.time, eta, nu)[0]
        plant.step(CMD, k)
    assert math.isfinite(plant.data.qpos[2])
    return seconds / (time.perf_counter() - start)


def make_sea(definition) -> Waves6:
    h = definition.waves
    waves = Waves(spectrum=WaveSpectrum(hs=0.15, tp=2.0), hull=BoxHull(L=h.x_fore - h.x_aft, B=1.08, T=h.T, rho=h.rho),
                  direction=math.radians(-150.0), n_frequencies=50, n_directions=5, drift=False,
                  rng=np.random.default_rng(1))
    assert waves.n_components == 250
    return Waves6(waves, h)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    definition = vessels.get("otter")
    sea = make_sea(definition)
    bare(new_plant(definition), 0.5)  # compile
    loop(new_plant(definition), 0.5, sea)
    rows = []
    for r in range(args.rounds):
        b = bare(new_plant(definition), args.seconds)
        flat = loop(new_plant(definition), args.seconds, None)
        wavy = loop(new_plant(definition), args.seconds, sea)
        rows.append((b, flat, wavy))
        print(f"round {r}: real-time factor bare mj_step {b:.1f}, flat water {flat:.1f}, waves (250) {wavy:.1f}; "
              f"waves/flat {flat / wavy:.3f}, waves/bare {b / wavy:.3f}, flat/bare {b / flat:.3f}")
    med = lambda i, j: statistics.median(row[i] / row[j] for row in rows)
    print(f"median cost ratio waves / flat water: {med(1, 2):.3f} (issue target <= 1.5); "
          f"waves / bare mj_step: {med(0, 2):.3f}; flat water / bare: {med(0, 1):.3f}")


if __name__ == "__main__":
    main()
