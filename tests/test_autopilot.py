"""Heading autopilot: the 30 deg step overshoot its pole placement predicts, on CyberShip II's two
propellers (allocation under saturation), and its gains."""
import numpy as np
import pytest

from usv_mj import scenario
from usv_mj.controllers.autopilot import autopilot_gains
from usv_mj.sim import Simulation

_STEP = np.radians(30.0)
_ZETA, _OMEGA = 0.5, 0.5


def _step(dynamics: bool, zeta=_ZETA):
    text = f"""
name = "step"
[simulation]
duration = 40.0
timestep = 0.001
log_rate = 50.0
control_rate = 50.0
[[vessels]]
name = "usv0"
model = "cybership2"
reference = {{ kind = "line", heading = {float(_STEP)!r}, speed = 0.0 }}
actuators = {{ kind = "thrusters", layout = "underactuated", dynamics = {str(dynamics).lower()} }}
controller = {{ kind = "autopilot", omega_n = {_OMEGA}, zeta = {zeta}, integral = false, reference_model = false }}
"""
    r = Simulation(scenario.parse(text)).run()
    assert r.status == "ok"
    return r.arrays


def test_gains_place_the_poles():
    kp, kd, ki = autopilot_gains(2.7, 1.9, 0.5, 0.8)
    poles = np.roots([2.7, 1.9 + kd, kp])          # m s^2 + (d + K_d) s + K_p
    np.testing.assert_allclose(np.abs(poles), 0.5, rtol=1e-12)
    np.testing.assert_allclose(-poles.real / np.abs(poles), 0.8, rtol=1e-12)
    assert ki == pytest.approx(0.05 * kp)


def test_a_30_deg_heading_step_overshoots_as_the_pole_placement_predicts():
    a = _step(dynamics=False)
    psi = a["eta"][:, 0, 2]
    predicted = np.exp(-np.pi * _ZETA / np.sqrt(1 - _ZETA ** 2))    # 16.3 %
    overshoot = (psi.max() - _STEP) / _STEP                        # measured 16.7 %
    assert overshoot == pytest.approx(predicted, rel=0.10)
    assert psi[-1] == pytest.approx(_STEP, abs=np.radians(0.1))
    assert not a["saturated"].any()
    np.testing.assert_allclose(a["tau"][:, 0, 1], 0.0, atol=1e-12)   # two aft propellers: no sway force


def _hold_against_a_yaw_disturbance(observer: str, feedforward: bool):
    text = f"""
name = "hold"
[simulation]
duration = 60.0
timestep = 0.001
log_rate = 10.0
control_rate = 100.0
[[vessels]]
name = "usv0"
model = "cybership2"
reference = {{ kind = "line", heading = 0.0, speed = 0.0 }}
disturbance = {{ kind = "constant", vec = [0.0, 0.0, {_D_YAW}] }}
actuators = {{ kind = "thrusters", layout = "underactuated", dynamics = false }}
observer = {{ kind = "{observer}" }}
controller = {{ kind = "autopilot", omega_n = {_OMEGA}, zeta = 0.8, integral = false, reference_model = false, feedforward = {str(feedforward).lower()} }}
"""
    r = Simulation(scenario.parse(text)).run()
    assert r.status == "ok"
    return r.arrays["eta"][-1, 0, 2]


_D_YAW = 0.05  # rad/s^2, a constant yaw disturbance (0.14 N m on CyberShip II's yaw inertia)


def test_observer_feed_forward_removes_the_offset_of_a_pd_heading_loop():
    # without an integral a PD loop holds psi~ = d / w_n^2 = 0.2 rad; the FT-DO's Delta_hat cancels it
    offset = _hold_against_a_yaw_disturbance("none", False)
    assert offset == pytest.approx(_D_YAW / _OMEGA ** 2, rel=0.05)      # measured 0.2026 rad (+1.3 %)
    held = _hold_against_a_yaw_disturbance("ftdo", True)
    assert abs(held) < 0.10 * abs(offset)                               # measured -0.0105 rad (5 %)
