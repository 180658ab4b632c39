"""Heading autopilot: the 30 deg step overshoot its pole placement predicts, on CyberShip II's two
propellers (allocation under saturation), and its gains."""
import numpy as np
import pytest

from usv_mj import heading_step, scenario
from usv_mj import hydrodynamics as hd
from usv_mj import vessels
from usv_mj.controllers.autopilot import AutopilotSpec, HeadingAutopilot, autopilot_gains, design_overshoot
from usv_mj.sim import Simulation

_STEP = np.radians(30.0)
_ZETA, _OMEGA = 0.5, 0.5


def _step(dynamics: bool, zeta=_ZETA):
    r = heading_step.run_step(_STEP, omega_n=_OMEGA, zeta=zeta, dynamics=dynamics)
    assert r.status == "ok"
    return r.arrays


def test_gains_place_the_poles():
    kp, kd, ki = autopilot_gains(2.7, 1.9, 0.5, 0.8)
    poles = np.roots([2.7, 1.9 + kd, kp])          # m s^2 + (d + K_d) s + K_p
    np.testing.assert_allclose(np.abs(poles), 0.5, rtol=1e-12)
    np.testing.assert_allclose(-poles.real / np.abs(poles), 0.8, rtol=1e-12)
    assert ki == pytest.approx(0.05 * kp)


def _yaw_design():
    """m = 1/(M^-1)_33, d = -N_r, T_n of CyberShip II's two propellers, the 50 Hz control period."""
    return (*heading_step.yaw_design(), 1 / 50.0)


def test_the_design_model_without_lag_is_the_second_order_formula():
    m, d, _, _ = _yaw_design()
    closed_form = np.exp(-np.pi * _ZETA / np.sqrt(1 - _ZETA ** 2))                          # 16.30 %
    fine = design_overshoot(m, d, _OMEGA, _ZETA, _STEP, period=1e-4, duration=30.0)
    assert fine == pytest.approx(closed_form, rel=1e-3)                                      # measured 16.30 %


@pytest.mark.parametrize("dynamics", [True, False])
def test_a_30_deg_heading_step_overshoots_as_the_design_model_predicts(dynamics):
    # the design model: m r' + d r = N, thrust lag T_n (0.1 s, the real propellers) or none, 50 Hz ZOH
    predicted = heading_step.predicted_overshoot(_STEP, omega_n=_OMEGA, zeta=_ZETA, dynamics=dynamics)
    a = _step(dynamics=dynamics)
    psi = a["eta"][:, 0, 2]
    overshoot = heading_step.overshoot(psi, _STEP)
    # measured: lag 19.00 % vs 18.75 % predicted (+1.3 %); ideal thrust 16.73 % vs 16.54 % (+1.2 %)
    assert overshoot == pytest.approx(predicted, rel=0.10)
    assert psi[-1] == pytest.approx(_STEP, abs=np.radians(0.1))
    assert not a["saturated"].any()
    np.testing.assert_allclose(a["tau"][:, 0, 1], 0.0, atol=1e-12)   # two aft propellers: no sway force


def test_the_lag_raises_the_overshoot_above_the_second_order_formula():
    m, d, lag, period = _yaw_design()
    with_lag = design_overshoot(m, d, _OMEGA, _ZETA, _STEP, time_constant=lag, period=period)
    assert with_lag > 1.1 * np.exp(-np.pi * _ZETA / np.sqrt(1 - _ZETA ** 2))               # 18.75 % vs 16.30 %


def test_the_reference_model_is_fossens_third_order_filter():
    # psi_d / psi_r = w^3 / ((s + w)(s^2 + 2 zeta w s + w^2)) (Fossen 2021, eq. 15.149), rate limit inactive
    from scipy import signal
    w, z, dt, step = 0.8, 1.0, 1e-3, np.radians(10.0)
    law = HeadingAutopilot(AutopilotSpec(omega_ref=w, zeta_ref=z, r_max=10.0), dt=dt,
                           params=hd.FleetParams((vessels.get("cybership2").hull,)), n=1)
    law.reset(0.0, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3, 3)))
    ref, zero = np.zeros((1, 3, 3)), np.zeros((1, 3))
    ref[0, 0, 2] = step
    psi = []
    for _ in range(15000):
        law.compute(0.0, zero, zero, ref, zero)
        psi.append(law.internals["psi_d"][0])
    t = dt * np.arange(1, 15001)
    _, expected = signal.step(([w ** 3], np.polymul([1, w], [1, 2 * z * w, w * w])), T=t)
    np.testing.assert_allclose(np.array(psi), step * expected, atol=1e-3 * step)   # measured 2.7e-4 step (forward Euler, dt = 1 ms)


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
    assert abs(held) < 2e-3 * abs(offset)                               # measured -4.4e-5 rad (2e-4 of it)


def _random_inputs(rng, n):
    eta, nu = rng.normal(size=(n, 3)) * [3, 3, 2], rng.normal(size=(n, 3)) * [0.5, 0.2, 0.3]
    ref = rng.normal(size=(n, 3, 3)) * 0.5
    return eta, nu, ref, rng.normal(size=(n, 3)) * 0.2


@pytest.mark.parametrize("layout, options", [("underactuated", {}), ("full", {}),
                                              ("underactuated", {"reference_model": False, "speed": 0.4}),
                                              ("full", {"integral": False, "feedforward": False}),
                                              ("underactuated", {"cancel_loads": False, "feedforward": True})])
def test_the_compiled_autopilot_is_its_numpy_twin_bit_for_bit(layout, options):
    rng = np.random.default_rng(7)
    n = 5
    params = hd.FleetParams((vessels.get("cybership2").hull,) * n)
    spec = AutopilotSpec(layout=layout, **options)
    a, b = (HeadingAutopilot(spec, dt=0.02, params=params, n=n) for _ in range(2))
    eta, nu, ref, dh = _random_inputs(rng, n)
    a.reset(0.0, eta, nu, ref)
    b.reset(0.0, eta, nu, ref)
    saturated = 0
    for k in range(200):
        eta, nu, ref, dh = _random_inputs(rng, n)
        tau_a = a.compute(0.0, eta, nu, ref, dh).copy()
        tau_b = b.compute_numpy(0.0, eta, nu, ref, dh)
        np.testing.assert_array_equal(tau_a, tau_b)
        np.testing.assert_array_equal(a.state, b.state)
        for key in a.internals:
            np.testing.assert_array_equal(a.internals[key], b.internals[key])
        saturated += int(a.internals["saturated"].any())
    assert saturated > 20          # both allocation paths ran (measured: saturated in most periods)


def test_the_kernel_spec_is_one_compute():
    params = hd.FleetParams((vessels.get("cybership2").hull,) * 2)
    law = HeadingAutopilot(AutopilotSpec(), dt=0.02, params=params, n=2)
    twin = HeadingAutopilot(AutopilotSpec(), dt=0.02, params=params, n=2)
    eta, nu, ref, dh = _random_inputs(np.random.default_rng(1), 2)
    law.reset(0.0, eta, nu, ref)
    twin.reset(0.0, eta, nu, ref)
    kernel, state = law.kernel_spec()
    out = np.zeros((2, 3))
    kernel(eta, nu, ref, dh, law.dt, out, *state)
    np.testing.assert_array_equal(out, twin.compute(0.0, eta, nu, ref, dh))
    assert state[4] is law.state          # the spec aliases the law's memory


_MISMATCH = '''
[[vessels]]
name = "usv0"
reference = {{ kind = "line", heading = 0.0, speed = 0.3 }}
actuators = {{ kind = "thrusters"{layout} }}
controller = {{ kind = "autopilot"{controller} }}
'''

# (case, actuators' layout, autopilot keys, the one-line error)
_MISMATCHES = [
    ("autopilot on another vessel", ', layout = "underactuated"', ', vessel = "otter"',
     "vessels[0].controller.vessel = 'otter': expected the vessel's model 'cybership2'"),
    ("autopilot layout the vessel has not", ', layout = "underactuated"', ', layout = "azipods"',
     "vessels[0].controller.layout = 'azipods': expected a thruster layout of cybership2: full, underactuated"),
    ("autopilot layout not the actuators'", ', layout = "full"', '',
     "vessels[0].controller.layout = 'underactuated': expected the actuators' layout 'full'"),
    ("autopilot layout not the default actuators'", '', ', layout = "underactuated"',
     "vessels[0].controller.layout = 'underactuated': expected the actuators' layout 'full'"),
    ("feed-forward without an observer", ', layout = "underactuated"', ', feedforward = true',
     "vessels[0].controller.feedforward = True: expected false without an observer"),
]


@pytest.mark.parametrize("layout, controller, expected", [c[1:] for c in _MISMATCHES], ids=[c[0] for c in _MISMATCHES])
def test_an_autopilot_on_other_thrusters_is_refused_in_one_line(tmp_path, capsys, layout, controller, expected):
    from usv_mj import cli
    path = tmp_path / "bad.toml"
    path.write_text(_MISMATCH.format(layout=layout, controller=controller))
    with pytest.raises(scenario.ScenarioError) as info:
        scenario.load(str(path))
    assert str(info.value).startswith(f"{path}: {expected}")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and expected in err and "Traceback" not in err


def test_matching_autopilot_and_actuators_load():
    for layout, controller in ((', layout = "underactuated"', ''), ('', ', layout = "full"')):
        assert scenario.parse(_MISMATCH.format(layout=layout, controller=controller)).vessels[0].controller.layout


def test_the_compiled_loop_runs_the_autopilot_kernel_bit_for_bit():
    # generalized actuators and a precomputed reference: Simulation takes the compiled loop (fastloop)
    text = f"""
name = "compiled"
[simulation]
duration = 20.0
timestep = 0.002
log_rate = 5.0
control_rate = 50.0
[[vessels]]
name = "usv0"
model = "cybership2"
reference = {{ kind = "line", heading = 0.6, speed = 0.3 }}
observer = {{ kind = "ftdo" }}
controller = {{ kind = "autopilot", layout = "full", feedforward = true }}
"""
    fast, slow = (Simulation(scenario.parse(text), compiled=c) for c in (True, False))
    assert fast._compiled_block() is not None and slow._compiled_block() is None
    a, b = fast.run().arrays, slow.run().arrays
    for key in ("eta", "nu", "tau", "psi_d", "u_d", "saturated"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    # the feed-forward subtracts only the external part of Delta_hat: the heading settles (measured
    # -0.0017 rad at 20 s); subtracting all of M R^T Delta_hat cancelled the damping twice (-0.33 rad, a limit cycle)
    assert abs(a["eta"][-1, 0, 2] - 0.6) < 0.02


def _otter_path(kind, gain=None):
    from usv_mj.registry import REFERENCES
    sc = scenario.load("otter_ilos_current")
    table = {"kind": kind, "waypoints": [[0.0, 0.0], [300.0, 0.0]], "lookahead": 10.0, "speed": 1.5}
    if gain is not None:
        table["gain"] = gain
    a = Simulation(sc.with_vessels([sc.vessels[0].replace(reference=REFERENCES.parse(table, "reference"))])).run().arrays
    return a["cross_track"][a["t"] > a["t"][-1] - 30.0, 0, 0]


def test_ilos_and_the_autopilot_hold_the_otter_on_its_path_in_a_cross_current():
    # 0.3 m/s across the path at U = 1.5 m/s, Delta = 10 m: LOS crabs off by Delta tan(beta) (measured
    # 1.962 m); ILOS (kappa 0.3) removes it: the last 30 s of 200 s measured |y_e| <= 0.0052 m
    plain, integral = _otter_path("los"), _otter_path("ilos", 0.3)
    assert plain.mean() == pytest.approx(10.0 * np.tan(np.arcsin(0.3 / 1.5)), rel=0.05)   # 2.041 m; measured -3.9 %
    assert np.abs(integral).max() < 0.01
