"""Integrator choice with numbers: position error against an independent reference, cost per step.

    python bench/integrators.py [--markdown] [--hulls 1 3 100]

Error: the CyberShip II hull (``models/cybership2``) through two open-loop manoeuvres of 60 s --
the thrust-and-turn of ``scenarios/open_loop_turn.toml`` (tau = [2, 0.5, 0.3]) and a zig-zag
(surge 3 N, yaw moment +-0.4 N m reversed every 10 s) -- in MuJoCo with each integrator and
step, against scipy's DOP853 at rtol = atol = 1e-12 on the numpy model
(``tests/physics_reference.py``, the reference the coupling's tests use); the largest position
error |(x, y) - (x, y)_ref| [m] and heading error [deg] over the samples taken every second.
Cost: microseconds per physics step per hull of a bare ``mj_step`` (hydrodynamic callback
installed), best of 3, process CPU time, for each hull count. Numbers in docs/integrators.md
come from ``--markdown``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import physics_reference as ref  # noqa: E402
from usv_mj import vessels  # noqa: E402

INTEGRATORS = ("RK4", "Euler", "implicitfast")
STEPS_MS = (1, 2, 5, 10)
X0 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def _per_second(segments):
    """The same piecewise-constant input, cut into 1 s pieces (a sample at every second)."""
    return [(1.0, tau) for duration, tau in segments for _ in range(int(round(duration)))]


MANOEUVRES = {"thrust and turn": _per_second(ref.THRUST_AND_TURN), "zig-zag": _per_second(ref.ZIGZAG)}


def errors(params, reference, segments, integrator, dt) -> tuple[float, float]:
    model, data, coupling = ref.mujoco_fleet([params], timestep=dt, integrator=integrator)
    got = ref.mujoco_trajectory(model, data, coupling, X0, segments)[:, 0]
    coupling.close()
    pos = float(np.max(np.hypot(*(got[:, :2] - reference[:, :2]).T)))
    head = float(np.max(np.abs(np.angle(np.exp(1j * (got[:, 2] - reference[:, 2]))))))
    return pos, np.degrees(head)


def cost_us(params, n, integrator, dt, steps=2000) -> float:
    model, data, coupling = ref.mujoco_fleet([params] * n, timestep=dt, integrator=integrator)
    data.ctrl[coupling.actuator_ids] = [2.0, 0.5, 0.3]
    for i, j in enumerate(coupling.dof):  # a 4 m grid (as fleet_grid100): no hull touches another
        data.qpos[j:j + 2] = 4.0 * (i % 10), 4.0 * (i // 10)
    steps = max(steps // n, 50)
    best = np.inf
    for _ in range(3):
        start = time.process_time()
        mujoco.mj_step(model, data, nstep=steps)
        best = min(best, time.process_time() - start)
    coupling.close()
    return best / steps / n * 1e6


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hulls", type=int, nargs="*", default=[1, 3, 100])
    parser.add_argument("--markdown", action="store_true", help="print the docs/integrators.md table")
    args = parser.parse_args(argv)
    params = vessels.get("cybership2").hull
    refs = {name: ref.reference_trajectory(params, X0, seg) for name, seg in MANOEUVRES.items()}
    cols = [f"{name} pos [m] / yaw [deg]" for name in MANOEUVRES] + [f"us/hull-step, {n} hull{'s' * (n > 1)}"
                                                                     for n in args.hulls]
    print(f"MuJoCo {mujoco.__version__}; reference: DOP853 rtol = atol = {ref.RTOL:g}, max over 1 s samples of 60 s")
    print("| integrator | step | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for integrator in INTEGRATORS:
        for ms in STEPS_MS:
            dt = ms / 1000.0
            cells = [("{:.1e} / {:.1e}".format(*errors(params, refs[name], seg, integrator, dt)))
                     for name, seg in MANOEUVRES.items()]
            cells += [f"{cost_us(params, n, integrator, dt):.2f}" for n in args.hulls]
            print(f"| {integrator} | {ms} ms | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
