"""The heading-step trial of the ``autopilot`` controller kind, and what its design model predicts.

A vessel at rest on its own thrusters (``layout``) is commanded a heading step by the autopilot
(PD by pole placement, ``omega_n``, ``zeta``; no integral, no reference model) at ``control_hz``;
its overshoot is compared with :func:`usv_mj.controllers.autopilot.design_overshoot` of the yaw
design model m r' + d r = N (m = 1 / (M^-1)_33, d = -N_r) with the thrusters' first-order lag
(:func:`yaw_design`) and the zero-order hold of the control period. Used by
``scripts/measure_autopilot.py`` (the README's numbers) and ``tests/test_autopilot.py``.
"""
from __future__ import annotations

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj import scenario, vessels
from usv_mj.controllers.autopilot import design_overshoot
from usv_mj.sim import RunResult, Simulation

__all__ = ["yaw_design", "step_scenario", "run_step", "overshoot", "predicted_overshoot"]


def yaw_design(vessel: str = "cybership2", layout: str = "underactuated") -> tuple[float, float, float]:
    """(m [kg m^2], d [kg m^2/s], T_n [s]): the yaw design model and the thrusters' time constant."""
    definition = vessels.get(vessel)
    m = 1.0 / np.linalg.inv(hd.mass_matrix(definition.hull))[2, 2]
    return m, -definition.hull.N_r, float(definition.layout(layout).time_constant[0])


def step_scenario(step: float, *, omega_n: float, zeta: float, dynamics: bool, control_hz: float = 50.0,
                  duration: float = 40.0, vessel: str = "cybership2", layout: str = "underactuated") -> str:
    """The scenario of a ``step`` [rad] heading step from rest (``dynamics``: the propeller lag)."""
    return f"""
name = "heading_step"
[simulation]
duration = {float(duration)!r}
timestep = 0.001
log_rate = {float(control_hz)!r}
control_rate = {float(control_hz)!r}
[[vessels]]
name = "usv0"
model = "{vessel}"
reference = {{ kind = "line", heading = {float(step)!r}, speed = 0.0 }}
actuators = {{ kind = "thrusters", layout = "{layout}", dynamics = {str(dynamics).lower()} }}
controller = {{ kind = "autopilot", omega_n = {omega_n}, zeta = {zeta}, integral = false, reference_model = false }}
"""


def run_step(step: float, **options) -> RunResult:
    """Run :func:`step_scenario` (same options)."""
    return Simulation(scenario.parse(step_scenario(step, **options), "heading step")).run()


def overshoot(psi: np.ndarray, step: float) -> float:
    """(max psi - step) / step of a heading history ``psi`` [rad] after a ``step`` [rad] from 0."""
    return float((np.max(psi) - step) / step)


def predicted_overshoot(step: float, *, omega_n: float, zeta: float, dynamics: bool, control_hz: float = 50.0,
                        vessel: str = "cybership2", layout: str = "underactuated") -> float:
    """The design model's overshoot of the same step (with the thrusters' lag when ``dynamics``)."""
    m, d, lag = yaw_design(vessel, layout)
    return design_overshoot(m, d, omega_n, zeta, step, time_constant=lag if dynamics else 0.0, period=1.0 / control_hz)
