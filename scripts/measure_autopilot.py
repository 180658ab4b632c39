"""The heading autopilot's 30 deg step on CyberShip II's two propellers (zeta 0.5, w_n 0.5, PD, no
reference model, 50 Hz) against its design model (usv_mj.controllers.autopilot.design_overshoot), with
the real propeller lag and with ideal thrust. Run: ``python scripts/measure_autopilot.py`` (~10 s)."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from usv_mj import hydrodynamics as hd, scenario, vessels  # noqa: E402
from usv_mj.controllers.autopilot import design_overshoot  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

STEP, ZETA, OMEGA, RATE = np.radians(30.0), 0.5, 0.5, 50.0


def measured(dynamics: bool) -> float:
    text = f"""
name = "step"
[simulation]
duration = 40.0
timestep = 0.001
log_rate = 50.0
control_rate = {RATE}
[[vessels]]
name = "usv0"
model = "cybership2"
reference = {{ kind = "line", heading = {float(STEP)!r}, speed = 0.0 }}
actuators = {{ kind = "thrusters", layout = "underactuated", dynamics = {str(dynamics).lower()} }}
controller = {{ kind = "autopilot", omega_n = {OMEGA}, zeta = {ZETA}, integral = false, reference_model = false }}
"""
    psi = Simulation(scenario.parse(text)).run().arrays["eta"][:, 0, 2]
    return (psi.max() - STEP) / STEP


def main() -> None:
    definition = vessels.get("cybership2")
    m = 1.0 / np.linalg.inv(hd.mass_matrix(definition.hull))[2, 2]
    d, lag = -definition.hull.N_r, float(definition.layout("underactuated").time_constant[0])
    print(f"second-order formula exp(-pi zeta / sqrt(1 - zeta^2)): {np.exp(-np.pi * ZETA / np.sqrt(1 - ZETA ** 2)):.2%}")
    for dynamics, t_n in ((True, lag), (False, 0.0)):
        pred = design_overshoot(m, d, OMEGA, ZETA, STEP, time_constant=t_n, period=1 / RATE)
        meas = measured(dynamics)
        print(f"propeller lag T_n = {t_n:g} s: measured overshoot {meas:.2%}, design model {pred:.2%} "
              f"({meas / pred - 1:+.1%})")


if __name__ == "__main__":
    main()
