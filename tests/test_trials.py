"""Manoeuvring trials: the simulator's turning circle against an independent integration of the same
model (scipy DOP853 on usv_mj.hydrodynamics with the same thrusts), and the trial quantities'
definitions on closed-form signals."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from usv_mj import hydrodynamics as hd
from usv_mj import trials, vessels
from usv_mj.actuation import ThrustAllocator, configuration_matrix

_RTOL_OTTER = 5e-6   # measured: advance 3.7e-7, tactical diameter 4.8e-7 (Otter vs DOP853); the issue asks <= 1 %
_RTOL_TRIAL = 2e-5   # measured: advance 7e-7, tactical diameter 2e-6 (RK4 dt = 2 ms, 50 Hz log); the issue asks <= 1 %


@pytest.fixture(scope="module")
def setup():
    return trials.setup("cybership2", "underactuated")


def test_setup_is_the_layouts_limits(setup):
    layout = vessels.get("cybership2").layout("underactuated")
    assert setup.surge_force == pytest.approx(0.5 * layout.f_max.sum(), rel=1e-9)    # X_0: half of full ahead
    # hard over: one propeller stopped, the other at 2 X_0 / 2 ... i.e. N = X_0 * 0.078 m
    assert setup.hard_over == pytest.approx(setup.surge_force * 0.078, rel=1e-9)
    assert setup.astern_force == pytest.approx(layout.f_min.sum(), rel=1e-9)


def _reference_turn(setup, duration):
    definition = vessels.get("cybership2")
    layout = definition.layout("underactuated")
    f = ThrustAllocator(layout).allocate([setup.surge_force, 0.0, setup.hard_over])[0]
    tau = configuration_matrix(layout) @ f
    sol = solve_ivp(lambda t, x: hd.dynamics(t, x, tau, definition.hull), (0.0, duration),
                    [0, 0, 0, setup.speed, 0, 0], method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=np.linspace(0.0, duration, int(duration * 200) + 1))
    return sol.t, sol.y[:3].T, sol.y[3:].T, f


def test_turning_circle_matches_an_independent_integration(setup):
    duration = 40.0
    sim = trials.run_trial(setup, duration, yaw_moment=setup.hard_over)
    t, eta, nu, f = _reference_turn(setup, duration)
    np.testing.assert_allclose(sim["ctrl"][5], f, rtol=1e-9)           # the same thrusts
    ours = trials.turning_quantities(sim["t"], sim["eta"], sim["nu"], setup.speed, setup.length)
    ref = trials.turning_quantities(t, eta, nu, setup.speed, setup.length)
    for key in ("advance", "tactical_diameter", "transfer", "turning_radius"):
        assert ours[key] == pytest.approx(ref[key], rel=_RTOL_TRIAL), key


def test_zigzag_quantities_on_a_known_heading_signal():
    t = np.linspace(0.0, 100.0, 100001)
    psi = np.radians(15.0) * np.sin(2 * np.pi * t / 40.0)     # overshoots a 10 deg zig-zag by 5 deg
    eta = np.stack([t, 0 * t, psi], -1)
    q = trials.zigzag_quantities(t, eta, 10.0)
    assert q["first_overshoot"] == pytest.approx(5.0, abs=1e-6)
    assert q["second_overshoot"] == pytest.approx(5.0, abs=1e-6)
    assert q["initial_turning_time"] == pytest.approx(40.0 / (2 * np.pi) * np.arcsin(10 / 15), abs=1e-4)


def test_imo_overshoot_limits_follow_length_over_speed():
    q = {"turning.advance_L": 4.0, "turning.tactical_diameter_L": 5.5, "zigzag10.first_overshoot": 12.0,
         "zigzag10.second_overshoot": 30.0, "zigzag20.first_overshoot": 20.0,
         "zigzag10.initial_turning_distance": 2.0, "crash_stop.track_reach": 10.0}
    rows = {r[0]: r for r in trials.imo_criteria(q, length=100.0, speed=5.0)}   # L/V = 20 s
    assert rows["advance / L"][3] and not rows["tactical diameter / L"][3]
    assert rows["10/10 first overshoot [deg]"][2].startswith("<= 15")       # 5 + 0.5 L/V
    assert rows["10/10 first overshoot [deg]"][3]
    assert rows["10/10 second overshoot [deg]"][2] == "<= 32.5"             # 17.5 + 0.75 L/V


def test_a_trial_log_carries_its_quantities(setup, tmp_path):
    import json

    from mcap.reader import make_reader
    trials.run_trial(setup, 2.0, tmp_path / "turning.mcap", lambda a: {"advance": 1.25}, yaw_moment=setup.hard_over)
    with open(tmp_path / "turning.mcap", "rb") as f:
        events = [json.loads(m.data) for _, ch, m in make_reader(f).iter_messages() if ch.topic == "/trials/results"]
    assert [e["advance"] for e in events] == [1.25]


def test_cli_names_an_unknown_vessel_and_exits_2(capsys, tmp_path):
    from usv_mj.cli import main
    assert main(["trials", "no_such_hull", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "vessel = 'no_such_hull': expected one of" in err and "cybership2" in err
    assert main(["trials", "cybership2", "--layout", "nope", "--out", str(tmp_path)]) == 2


def test_the_straight_course_eigenvalue_is_the_linear_sway_yaw_model(setup):
    # closed form: A = M_vr^-1 (-(D_lin + C_lin)) in sway-yaw at u_0, from the hull's derivatives
    h = vessels.get("cybership2").hull
    u = setup.speed
    m_rb = np.array([[h.m, h.m * h.x_g], [h.m * h.x_g, h.I_z]])
    m_a = -np.array([[h.Y_vdot, h.Y_rdot], [h.N_vdot, h.N_rdot]])
    # linear damping and Coriolis (rigid body + added mass) about nu = [u, 0, 0] (Fossen 2021, eq. 6.x)
    n = np.array([[-h.Y_v, -h.Y_r + (h.m - h.X_udot) * u],
                  [-h.N_v + (h.X_udot - h.Y_vdot) * u, -h.N_r + h.m * h.x_g * u - h.Y_rdot * u]])
    expected = np.linalg.eigvals(-np.linalg.solve(m_rb + m_a, n)).real.max()
    assert trials.course_eigenvalue(setup) == pytest.approx(expected, rel=1e-6)   # measured +0.817 1/s


def test_spiral_loop_of_a_cubic_curve():
    # delta = r^3 - r: turning points r = -+1/sqrt(3) (delta = +-2/(3 sqrt 3)), stable zeros r = +-1
    r = np.linspace(-1.5, 1.5, 30001)
    loop = trials.spiral_loop({"r": r, "delta_deg": r ** 3 - r, "N": 2 * (r ** 3 - r)})
    assert loop["loop_width_deg"] == pytest.approx(4 / (3 * np.sqrt(3)), rel=1e-6)
    assert loop["loop_width_N"] == pytest.approx(8 / (3 * np.sqrt(3)), rel=1e-6)
    assert loop["loop_height"] == pytest.approx(2.0, rel=1e-6)
    assert trials.spiral_loop({"r": r, "delta_deg": r, "N": r})["loop_width_deg"] == 0.0   # stable: no loop


def _curve_rate(curve, delta, sign):
    """r on the stable branch of sign ``sign`` of the steady-turn curve where it has steering ``delta``."""
    r, d = curve["r"], curve["delta_deg"]
    k = np.flatnonzero(np.diff(d) < 0)
    branch = slice(k[-1] + 1, None) if sign > 0 else slice(0, k[0] + 1)
    return np.interp(delta, d[branch], r[branch])


def test_the_spiral_both_ways_stays_on_the_steady_turn_curve(setup):
    # CyberShip II at u_0: a steady port turn at hard over stays a port turn at hard over to starboard
    curve = trials.steady_turn_curve(setup)
    loop = trials.spiral_loop(curve)
    assert loop["loop_width_deg"] / 2 > trials.HARD_OVER_DEG        # measured +-77.93 deg: wider than +-35
    port = trials.run_trial(setup, 60.0, yaw_moment=setup.hard_over)
    r_port = port["nu"][-1, 2]
    assert r_port == pytest.approx(_curve_rate(curve, 35.0, +1), rel=1e-4)          # measured 0.3101 (3e-6)
    stbd = trials.run_trial(setup, 40.0, nu0=port["nu"][-1], yaw_moment=-setup.hard_over)
    assert stbd["nu"][-1, 2] == pytest.approx(_curve_rate(curve, -35.0, +1), rel=1e-4)   # measured 0.2102 (still port)


@pytest.mark.parametrize("fraction, reverses", [(0.05, True), (0.5, False)])
def test_a_zigzag_reverses_exactly_when_its_steering_leaves_the_spiral_loop(fraction, reverses):
    # u_0 0.266 m/s: loop +-2.39 deg, the 10/10 zig-zag comes back (first overshoot measured 3.18 deg);
    # u_0 0.767 m/s: loop +-77.9 deg, beyond hard over: the heading never returns (physics, not timing)
    s = trials.setup("cybership2", "underactuated", fraction)
    curve = trials.steady_turn_curve(s)
    half = trials.spiral_loop(curve)["loop_width_deg"] / 2
    assert (half < 10.0) == reverses
    a = trials.run_trial(s, 120.0, yaw_moment=s.hard_over * 10 / 35, zigzag_deg=10.0)
    q = trials.zigzag_quantities(a["t"], a["eta"], 10.0, a["nu"])
    assert np.isfinite(q["first_overshoot"]) == reverses
    if not reverses:   # still turning to port, at the steady-turn curve's rate for -10 deg (0.2486 rad/s)
        assert q["final_rate"] == pytest.approx(_curve_rate(curve, -10.0, +1), rel=1e-3)   # measured 2e-6


# --- the Otter (6 DOF, two propellers) against tests/otter_reference.py (Fossen's matrix form, DOP853) ---

def _otter_reference_turn(s, duration):
    """Approach at X_0 then hard over, the shaft speeds the propellers' allocation gives, integrated
    by DOP853 on the independent Otter; planar world/FLU arrays from the steering start, its frame."""
    import otter_reference as ref
    from usv_mj.actuation import PropellerAllocation
    allocation = PropellerAllocation(vessels.get("otter").hull)
    otter, x = ref.Otter(), np.zeros(14)
    n_straight, n_turn = allocation.allocate([s.surge_force, 0.0, 0.0]), allocation.allocate([s.surge_force, 0.0, s.hard_over])
    x = solve_ivp(lambda t, y: otter.f(t, y, n_straight), (0.0, s.approach), x, method="DOP853",
                  rtol=ref.RTOL, atol=ref.ATOL).y[:, -1]
    t = np.linspace(0.0, duration, int(duration * 200) + 1)
    sol = solve_ivp(lambda t, y: otter.f(t, y, n_turn), (0.0, duration), x, method="DOP853", rtol=ref.RTOL,
                    atol=ref.ATOL, t_eval=t)
    north, east, psi = sol.y[0], -sol.y[1], -sol.y[5]            # NED/FRD -> world z up / FLU
    c, sn = np.cos(psi[0]), np.sin(psi[0])
    dx, dy = north - north[0], east - east[0]
    eta = np.stack([c * dx + sn * dy, -sn * dx + c * dy, psi - psi[0]], -1)
    nu = np.stack([sol.y[6], -sol.y[7], -sol.y[11]], -1)
    return sol.t, eta, nu, x


@pytest.fixture(scope="module")
def otter_setup():
    return trials.setup("otter")


def test_the_otter_trials_steer_by_differential_thrust_of_its_propellers(otter_setup):
    s = otter_setup
    assert s.dynamics == "otter_6dof" and "differential thrust of the two propellers" in s.steering()
    hull = vessels.get("otter").hull
    full = hull.params.k_pos * hull.n_max ** 2                        # one propeller's bollard pull, 119.68 N
    assert s.surge_force == pytest.approx(full, rel=1e-9)             # half of both: one propeller's worth
    assert s.hard_over == pytest.approx(abs(hull.l2) * full, rel=1e-9)   # one at full, the other stopped
    assert s.astern_force == pytest.approx(-2 * hull.params.k_neg * hull.n_min ** 2, rel=1e-9)


def test_the_otter_turning_circle_matches_an_independent_integration(otter_setup):
    s = otter_setup
    duration = 40.0
    sim = trials.run_trial(s, duration, yaw_moment=s.hard_over)
    t, eta, nu, x_approach = _otter_reference_turn(s, duration)
    assert s.speed == pytest.approx(x_approach[6], rel=1e-6)          # u_0 at the end of the approach
    ours = trials.turning_quantities(sim["t"], sim["eta"], sim["nu"], s.speed, s.length)
    ref = trials.turning_quantities(t, eta, nu, s.speed, s.length)
    for key in ("advance", "tactical_diameter", "transfer", "turning_radius"):
        assert ours[key] == pytest.approx(ref[key], rel=_RTOL_OTTER), key


def test_the_otters_straight_course_eigenvalue_is_the_independent_models(otter_setup):
    # the same sway-yaw linearisation at the trim, on tests/otter_reference.py (matrix form)
    import otter_reference as ref
    from usv_mj.actuation import PropellerAllocation
    otter = ref.Otter()
    n = PropellerAllocation(vessels.get("otter").hull).allocate([otter_setup.surge_force, 0.0, 0.0])
    x = solve_ivp(lambda t, y: otter.f(t, y, n), (0.0, 60.0), np.zeros(14), method="DOP853", rtol=1e-10,
                  atol=1e-12).y[:, -1]
    jac, h = np.zeros((2, 2)), 1e-7
    for j, k in enumerate((7, 11)):
        d = np.zeros(14)
        d[k] = h
        jac[:, j] = ((otter.f(0.0, x + d, n) - otter.f(0.0, x - d, n)) / (2 * h))[[7, 11]]
    expected = np.linalg.eigvals(jac).real.max()
    assert expected > 0                                                  # unstable at u_0 = 1.64 m/s: +0.360 1/s
    assert trials.course_eigenvalue(otter_setup) == pytest.approx(expected, rel=1e-5)
