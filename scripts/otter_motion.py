"""Heave, roll and pitch of every 6-DOF vessel of a scenario: ``python scripts/otter_motion.py SCENARIO T``.

Runs the scenario for T seconds and prints, per 6-DOF vessel, the standard deviation of z [m] and
of roll and pitch [deg] (world z up / body FLU, ``eta6`` of the log), the mean roll [deg] and body
sway speed v [m/s] over the run's last quarter (a steady heel and crab, e.g. in wind), and where it ended.
"""
import sys

import numpy as np

from usv_mj import scenario
from usv_mj.sim import Simulation


def main(path: str, duration: float) -> None:
    sim = Simulation(scenario.load(path))
    a = sim.run(duration=duration).arrays
    for i, name in enumerate(sim.names):
        e = a["eta6"][:, i] if "eta6" in a else None
        if e is None or not np.isfinite(e).all():
            continue
        last = slice(3 * len(e) // 4, None)
        print(f"{name}: heave std {e[:, 2].std():.2f} m, roll std {np.degrees(e[:, 3].std()):.1f} deg, "
              f"pitch std {np.degrees(e[:, 4].std()):.1f} deg over {duration:g} s; last quarter: mean roll "
              f"{np.degrees(e[last, 3].mean()):+.2f} deg, mean sway v {a['nu6'][last, i, 1].mean():+.3f} m/s; "
              f"ends at x = {e[-1, 0]:.1f} m, y = {e[-1, 1]:.1f} m")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]))
