"""The heading autopilot's 30 deg step on CyberShip II's two propellers (zeta 0.5, w_n 0.5, PD, no
reference model, 50 Hz) against its design model (usv_mj.heading_step), with the real propeller lag
and with ideal thrust. Run: ``python scripts/measure_autopilot.py`` (~10 s)."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from usv_mj import heading_step  # noqa: E402

STEP, ZETA, OMEGA = np.radians(30.0), 0.5, 0.5


def main() -> None:
    print(f"second-order formula exp(-pi zeta / sqrt(1 - zeta^2)): {np.exp(-np.pi * ZETA / np.sqrt(1 - ZETA ** 2)):.2%}")
    lag = heading_step.yaw_design()[2]
    for dynamics, t_n in ((True, lag), (False, 0.0)):
        pred = heading_step.predicted_overshoot(STEP, omega_n=OMEGA, zeta=ZETA, dynamics=dynamics)
        psi = heading_step.run_step(STEP, omega_n=OMEGA, zeta=ZETA, dynamics=dynamics).arrays["eta"][:, 0, 2]
        meas = heading_step.overshoot(psi, STEP)
        print(f"propeller lag T_n = {t_n:g} s: measured overshoot {meas:.2%}, design model {pred:.2%} "
              f"({meas / pred - 1:+.1%})")


if __name__ == "__main__":
    main()
