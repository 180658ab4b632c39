"""LOS, ILOS and ALOS in a 0.05 m/s cross current (scenarios/cybership2_los_current.toml): the
cross-track error over the last 30 s of 250 s. Run: ``python scripts/measure_los.py`` (~40 s).
``python scripts/measure_los.py otter``: LOS and ILOS on the Otter in a 0.3 m/s cross current
(scenarios/otter_ilos_current.toml, last 30 s of 200 s; ~30 s)."""
from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from usv_mj import scenario  # noqa: E402
from usv_mj.registry import REFERENCES  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402


def main() -> None:
    otter = sys.argv[1:] == ["otter"]
    sc = scenario.load("otter_ilos_current" if otter else "cybership2_los_current")
    v = sc.vessels[0]
    cases = (("los", None), ("ilos", 0.3)) if otter else (("los", None), ("ilos", 0.05), ("alos", 0.005))
    for kind, gain in cases:
        table = {"kind": kind, "waypoints": [[0.0, 0.0], [300.0 if otter else 200.0, 0.0]],
                 "lookahead": 10.0 if otter else 2.0, "speed": 1.5 if otter else 0.3}
        if gain is not None:
            table["gain"] = gain
        arrays = Simulation(sc.with_vessels([v.replace(reference=REFERENCES.parse(table, "reference"))])).run().arrays
        ye = arrays["cross_track"][arrays["t"] > arrays["t"][-1] - 30.0, 0, 0]
        print(f"{kind:5s} gain {gain!s:6s} cross-track over the last 30 s: mean {ye.mean():+.4f} m, "
              f"max |y_e| {np.abs(ye).max():.4f} m")


if __name__ == "__main__":
    main()
